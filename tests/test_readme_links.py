"""The relative links of the top-level Markdown files lead to files that exist.

The pages under ``docs/`` are checked by ``mkdocs build --strict`` (``make docs-check``); README.md, CHANGELOG.md
and the other top-level files are not part of that site, so their links are checked here.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FILES = sorted(ROOT.glob("*.md"))
LINK = re.compile(r"\]\(([^)\s]+)\)")


def _relative_links(path: Path) -> list[str]:
    targets = LINK.findall(path.read_text(encoding="utf-8"))
    return [t for t in targets if not re.match(r"^[a-z][a-z0-9+.-]*:", t) and not t.startswith("#")]


def test_readme_has_links_to_check() -> None:
    assert "docs/guide.md" in {t.split("#")[0] for t in _relative_links(ROOT / "README.md")}


@pytest.mark.parametrize("path", FILES, ids=[p.name for p in FILES])
def test_relative_links_exist(path: Path) -> None:
    missing = [t for t in _relative_links(path) if not (path.parent / t.split("#")[0]).exists()]
    assert not missing, f"{path.name}: links to missing files: {', '.join(missing)}"

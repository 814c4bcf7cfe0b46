"""The release's version is written once (``boundtrack._version``) and every place that repeats it agrees."""

from __future__ import annotations

import importlib.metadata
import re
from pathlib import Path

import boundtrack

ROOT = Path(__file__).resolve().parents[1]


def test_version_agrees_everywhere() -> None:
    v = boundtrack.__version__
    assert re.fullmatch(r"\d+\.\d+\.\d+", v), v
    assert importlib.metadata.version("boundtrack") == v  # pyproject.toml reads _version.py
    cff = (ROOT / "CITATION.cff").read_text(encoding="utf-8")
    assert re.search(rf"^version: {re.escape(v)}$", cff, re.M), "CITATION.cff's version"
    changelog = (ROOT / "CHANGELOG.md").read_text(encoding="utf-8")
    releases = re.findall(r"^## \[(\d+\.\d+\.\d+)\] - (\d{4}-\d{2}-\d{2})$", changelog, re.M)
    assert releases and releases[0][0] == v, "CHANGELOG.md's newest release is the package's version"
    assert re.search(rf"^date-released: {releases[0][1]}$", cff, re.M), "CITATION.cff's date is the release's"
    # Unreleased changes go above the newest release.
    assert changelog.index("## [Unreleased]") < changelog.index(f"## [{v}]")

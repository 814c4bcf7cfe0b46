"""A griffe extension for the API reference: boundtrack's docstring habits, read as numpy style.

boundtrack's docstrings write parameters on one line, ``name : what it is, with units``, where numpy style
wants ``name : type`` and the description indented below it; read as numpy, the description would land in the
type column. This extension moves the text after `` : `` of such a line to an indented description line, in
the ``Parameters``, ``Other Parameters`` and ``Attributes`` sections. It also turns the Sphinx roles the
docstrings use (``:class:`Name```, ``:func:`~mod.f```) into code spans, which Markdown renders.

Only the text given to the documentation generator changes; the source and ``help()`` are untouched.
"""

from __future__ import annotations

import re
from typing import Any

import griffe

_SECTIONS = {"parameters", "other parameters", "attributes"}
_ITEM = re.compile(r"^(?P<indent>\s*)(?P<names>[A-Za-z_*][\w*]*(?:\s*,\s*[A-Za-z_*][\w*]*)*) : (?P<text>\S.*)$")
_ROLE = re.compile(r":(?:py:)?(?:class|func|meth|data|attr|mod|exc|obj|const):`~?([^`]+)`")


def rewrite(text: str) -> str:
    """The docstring ``text`` with one-line parameter descriptions moved below their names (see module).

    Outside a numpy section, a run of such lines after a blank line becomes a Markdown list instead, so that
    it does not render as one run-on paragraph.
    """
    lines = _ROLE.sub(r"``\1``", text).split("\n")
    out: list[str] = []
    section: str | None = None
    base: int | None = None  # indentation of the items of the current section or list
    for i, line in enumerate(lines):
        nxt = lines[i + 1] if i + 1 < len(lines) else ""
        indent = len(line) - len(line.lstrip())
        if line.strip() and re.fullmatch(r"\s*-{3,}\s*", nxt):
            section, base = line.strip().lower(), None
            out.append(line)
            continue
        m = _ITEM.match(line)
        if section is None and m and (base == indent or (base is None and (not out or not out[-1].strip()))):
            base = indent
            out.append(f"{m.group('indent')}- ``{m.group('names')}``: {m.group('text')}")
            continue
        if section in _SECTIONS and m and (base is None or indent == base):
            base = indent
            out.append(f"{m.group('indent')}{m.group('names')}")
            out.append(f"{m.group('indent')}    {m.group('text')}")
            continue
        if line.strip() and base is not None and indent <= base and (section is None or indent < base):
            base = None  # text back at (or, in a section, left of) the items' indentation ends them
            if section is not None:
                section = None
        out.append(line)
    return "\n".join(out)


class OneLineParameters(griffe.Extension):
    """Apply :func:`rewrite` to every docstring as griffe loads it."""

    def on_instance(self, *, node: Any, obj: griffe.Object, agent: Any, **kwargs: Any) -> None:
        """Rewrite ``obj``'s docstring, if it has one."""
        if obj.docstring is not None:
            obj.docstring.value = rewrite(obj.docstring.value)

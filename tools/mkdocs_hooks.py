"""mkdocs hooks: text generated from the installed package at build time, so these parts never go stale.

Markers, each alone on a line of a page:

``<!-- cli-help COMMAND -->``
    the output of ``boundtrack COMMAND --help`` in a code block (``<!-- cli-help -->``: ``boundtrack --help``).
``<!-- cli-help-rest -->``
    a section with the help of every command the page names no marker for, so a newly registered command is
    documented by its own ``--help`` as soon as it exists.
``<!-- scenario-list -->``
    the table printed by ``boundtrack scenarios``.

A marker naming an unknown command fails the build.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import re

from mkdocs.exceptions import PluginError

_MARKER = re.compile(r"^<!-- (cli-help(?: (?P<cmd>[\w-]+))?|cli-help-rest|scenario-list) -->$", re.MULTILINE)
_WIDTH = 100


def _parsers() -> tuple[argparse.ArgumentParser, dict[str, argparse.ArgumentParser], dict[str, str]]:
    from boundtrack.cli.main import build_parser

    root = build_parser()
    sub = next(a for a in root._actions if isinstance(a, argparse._SubParsersAction))
    summaries = {a.dest: a.help or "" for a in sub._choices_actions}
    return root, dict(sub.choices), summaries


def _help(parser: argparse.ArgumentParser) -> str:
    cls = parser.formatter_class
    parser.formatter_class = lambda prog: cls(prog, width=_WIDTH)
    try:
        text = parser.format_help()
    finally:
        parser.formatter_class = cls
    return f"```text\n{text.rstrip()}\n```"


def _scenario_table() -> str:
    from boundtrack.cli.main import main

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(["scenarios"])
    if code != 0:
        raise PluginError(f"'boundtrack scenarios' exited {code}")
    rows = ["| scenario | description |", "|---|---|"]
    for line in out.getvalue().splitlines():
        if line.strip():
            name, _, desc = line.strip().partition(" ")
            rows.append(f"| `{name}` | {desc.strip().replace('|', '&#124;')} |")
    return "\n".join(rows)


def on_page_markdown(markdown: str, page, config, files) -> str:
    """Replace the markers of this page (see the module docstring)."""
    if "<!-- cli-help" not in markdown and "<!-- scenario-list -->" not in markdown:
        return markdown
    root, commands, summaries = _parsers()
    named = {m.group("cmd") for m in _MARKER.finditer(markdown) if m.group(1).startswith("cli-help ")}
    unknown = sorted(named - set(commands))
    if unknown:
        raise PluginError(f"{page.file.src_path}: cli-help marker for unknown command(s) {', '.join(unknown)}")

    def replace(m: re.Match[str]) -> str:
        kind, cmd = m.group(1), m.group("cmd")
        if kind == "scenario-list":
            return _scenario_table()
        if kind == "cli-help-rest":
            parts = []
            for name, parser in commands.items():
                if name not in named:
                    summary = summaries.get(name, "")
                    summary = f"{summary[:1].upper()}{summary[1:]}.\n\n" if summary else ""
                    parts.append(f"## `boundtrack {name}`\n\n{summary}{_help(parser)}")
            return "\n\n".join(parts)
        return _help(commands[cmd] if cmd else root)

    return _MARKER.sub(replace, markdown)

"""Every shell and Python example of README.md and docs/ runs as written.

What a page's fenced blocks mean here:

* ```` ```python ````: run in its own Python subprocess, in the page's folder, with ``MPLBACKEND=Agg``. A
  top-level expression or ``print(x)`` whose trailing comment is a list of values (``# 0.0104 m``,
  ``# 0.98965..., 0.94, 'v_bound'``) is checked against them: a number to half a unit of its last digit, or,
  ending in ``...``, as a truncation; a quoted string, True, False or None exactly.
* ```` ```sh ````, ```` ```bash ````, ```` ```shell ````: every command (continuation lines joined) is a
  ``boundtrack`` command, run by bash in the page's folder with the installed CLI first on PATH; exit 0.
* ```` ```console ````: the lines starting with ``$ `` are commands, the lines after one its output; each
  shown line must appear in what it prints (``...`` stands for anything), and the exit code is 2 when the
  shown output is a ``boundtrack: error:`` line, else 0.
* ``<!-- file: NAME -->`` just before a block: its text is the file NAME, written into the folder of every
  page before its examples run (data an example reads, e.g. the user's CSV).
* ``<!-- skip-test: reason -->`` just before a block: not run here, for the reason given (a long full run, a
  cluster, an installation). The reason is required.

A block without a language that holds a command line fails: tag it (``sh``, ``console``, or ``text`` for a
synopsis that is not meant to run). The examples of a page run in order, in one temporary folder.
"""

from __future__ import annotations

import ast
import math
import os
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
BIN = Path(sys.executable).parent
SHELL_LANGS = frozenset({"sh", "bash", "shell", "console"})
#: Longest a single example may take (s): the slowest run here is a few tens of seconds on a loaded machine.
TIMEOUT = 300

_FENCE = re.compile(r"^(?P<indent>[ \t]*)(?P<fence>`{3,}|~{3,})(?P<lang>[\w+-]*)[^\n]*$")
_MARK = re.compile(r"^<!--\s*(?P<key>skip-test|file)\s*:\s*(?P<value>.*?)\s*-->$")
_COMMANDISH = re.compile(r"^(\$ |boundtrack |pip |make |python )")


@dataclass(frozen=True)
class Block:
    page: Path
    line: int  # 1-based line of the opening fence
    lang: str
    text: str
    skip: str | None  # the reason, or None
    file: str | None  # the file name the block is the text of, or None

    @property
    def where(self) -> str:
        return f"{self.page.relative_to(ROOT)}:{self.line}"


def blocks(page: Path) -> list[Block]:
    """The fenced code blocks of ``page``, with the marker on the nearest non-blank line before each."""
    lines = page.read_text(encoding="utf-8").splitlines()
    out: list[Block] = []
    i = 0
    while i < len(lines):
        m = _FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        fence, indent = m.group("fence"), len(m.group("indent"))
        j = i + 1
        while j < len(lines) and not (lines[j].strip().startswith(fence) and lines[j].strip().strip(fence[0]) == ""):
            j += 1
        body = "\n".join(line[indent:] if line[:indent].strip() == "" else line for line in lines[i + 1:j])
        k = i - 1
        while k >= 0 and not lines[k].strip():
            k -= 1
        mark = _MARK.match(lines[k].strip()) if k >= 0 else None
        skip = mark.group("value") if mark and mark.group("key") == "skip-test" else None
        file = mark.group("value") if mark and mark.group("key") == "file" else None
        out.append(Block(page, i + 1, m.group("lang").lower(), body + "\n", skip, file))
        i = j + 1
    return out


ALL = [b for p in PAGES for b in blocks(p)]
RUNNABLE = [b for b in ALL if b.lang in SHELL_LANGS | {"python"} and b.skip is None and b.file is None]
EXAMPLE_PAGES = sorted({b.page for b in RUNNABLE})


def data_files() -> dict[str, str]:
    """Every ``<!-- file: NAME -->`` block of the docs, by name (a name is declared once)."""
    files: dict[str, str] = {}
    for b in ALL:
        if b.file is not None:
            assert b.file not in files, f"{b.where}: file {b.file} is declared twice"
            files[b.file] = b.text
    return files


# --- what a block holds --------------------------------------------------------------------------------------

def shell_commands(block: Block) -> list[tuple[str, list[str]]]:
    """``(command, shown output lines)`` of a shell or console block, continuation lines joined."""
    out: list[tuple[str, list[str]]] = []
    pending: str | None = None  # a command whose line ended with a backslash
    for raw in block.text.splitlines():
        if pending is not None:
            line = f"{pending} {raw.strip()}"
        elif block.lang == "console":
            if not raw.startswith("$ "):
                if out:
                    out[-1][1].append(raw)
                continue
            line = raw[2:].strip()
        else:
            if not raw.strip() or raw.lstrip().startswith("#"):
                continue
            line = raw.strip()
        if line.endswith("\\"):
            pending = line[:-1].rstrip()
            continue
        pending = None
        out.append((line, []))
    return out


_NUMBER = re.compile(r"^(?P<num>[-+]?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?)(?P<trunc>\.\.\.)?(?:\s+[^\s,]+)?$")


def expected_values(comment: str) -> list[object] | None:
    """The values a trailing comment states (``0.0104 m``, ``0.98965..., 'v_bound'``), or None if it is prose."""
    items = [s.strip() for s in re.split(r",\s+(?=(?:[^'\"]*['\"][^'\"]*['\"])*[^'\"]*$)", comment.strip())]
    values: list[object] = []
    for item in items:
        if item in ("True", "False", "None"):
            values.append({"True": True, "False": False, "None": None}[item])
        elif len(item) >= 2 and item[0] == item[-1] and item[0] in "'\"":
            values.append(item[1:-1])
        elif m := _NUMBER.match(item):
            values.append(("truncated" if m.group("trunc") else "rounded", m.group("num")))
        else:
            return None
    return values or None


def matches(value: object, expected: object) -> bool:
    if isinstance(expected, tuple):
        kind, text = expected
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return False
        digits = len(text.split(".")[1]) if "." in text and "e" not in text.lower() else 0
        e, v = float(text), float(value)
        if kind == "truncated":
            lo, hi = sorted((e, e + math.copysign(10.0**-digits, e if e else v)))
            return lo - 1e-12 <= v <= hi + 1e-12
        return abs(v - e) <= 0.5 * 10.0**-digits * (1 + 1e-9) if "e" not in text.lower() else math.isclose(v, e)
    return value == expected if isinstance(expected, str) else value is expected


_CHECK = '''
def __doc_check(line, value, expected):
    from test_doc_examples import matches
    got = value if isinstance(value, tuple) and len(expected) > 1 else (value,)
    if len(got) != len(expected) or not all(matches(g, e) for g, e in zip(got, expected)):
        raise AssertionError(f"line {line} of the block: got {value!r}, the doc says {expected!r}")
    return value
'''


def instrument(source: str) -> str:
    """``source`` with every top-level expression or print(...) that states its values checked against them."""
    tree = ast.parse(source)
    lines = source.splitlines()
    checked = 0
    for node in tree.body:
        if not isinstance(node, ast.Expr):
            continue
        tail = lines[node.end_lineno - 1][node.end_col_offset:]
        if not tail.strip().startswith("#"):
            continue
        expected = expected_values(tail.strip()[1:])
        if expected is None:
            continue
        call = node.value
        is_print = (isinstance(call, ast.Call) and isinstance(call.func, ast.Name) and call.func.id == "print"
                    and call.args and not call.keywords and not any(isinstance(a, ast.Starred) for a in call.args))
        if is_print:  # print(a) checks a; print(a, b, ...) checks the tuple (a, b, ...) and prints it the same
            target = call.args[0] if len(call.args) == 1 else ast.Tuple(list(call.args), ast.Load())
        else:
            target = call
        check = ast.Call(ast.Name("__doc_check", ast.Load()),
                         [ast.Constant(node.lineno), target, ast.Constant(expected)], [])
        if is_print:
            call.args = [check] if len(call.args) == 1 else [ast.Starred(check, ast.Load())]
        else:
            node.value = check
        checked += 1
    if not checked:
        return source
    return _CHECK + ast.unparse(ast.fix_missing_locations(tree)) + "\n"


# --- running ------------------------------------------------------------------------------------------------

def _env() -> dict[str, str]:
    env = dict(os.environ, MPLBACKEND="Agg", PATH=f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}")
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(Path(__file__).parent), env.get("PYTHONPATH", "")]))
    return env


def run_python(block: Block, cwd: Path) -> str | None:
    """Run a Python block; the failure as text, or None."""
    script = cwd / f"_example_{block.line}.py"
    script.write_text(instrument(block.text), encoding="utf-8")
    try:
        proc = subprocess.run([sys.executable, script.name], cwd=cwd, env=_env(), capture_output=True, text=True,
                              timeout=TIMEOUT)
    except subprocess.TimeoutExpired:
        return f"{block.where}: did not finish in {TIMEOUT} s"
    if proc.returncode != 0:
        return f"{block.where}: exit {proc.returncode}\n{block.text}\n{proc.stderr[-3000:]}"
    return None


def _shown_line_regex(line: str) -> re.Pattern[str]:
    parts = re.split(r"\(?\.\.\.\)?", line.strip())
    return re.compile(".*".join(re.escape(p) for p in parts))


def run_shell(block: Block, cwd: Path) -> str | None:
    """Run the commands of a shell or console block; the first failure as text, or None."""
    commands = shell_commands(block)
    if not commands:
        return f"{block.where}: a {block.lang} block with no command (tag it text, or mark it skip-test)"
    for command, shown in commands:
        words = shlex.split(command, comments=True)
        if not words or words[0] != "boundtrack":
            return (f"{block.where}: `{command}` is not a boundtrack command: make it one, or mark the block "
                    "<!-- skip-test: reason -->")
        try:
            proc = subprocess.run(["bash", "-c", command], cwd=cwd, env=_env(), capture_output=True, text=True,
                                  timeout=TIMEOUT)
        except subprocess.TimeoutExpired:
            return f"{block.where}: `{command}` did not finish in {TIMEOUT} s"
        output = proc.stdout + proc.stderr
        want_rc = 2 if any(s.startswith("boundtrack: error:") for s in shown) else 0
        if proc.returncode != want_rc:
            return f"{block.where}: `{command}` exited {proc.returncode} (expected {want_rc})\n{output[-3000:]}"
        for s in filter(str.strip, shown):
            if not _shown_line_regex(s).search(output):
                return f"{block.where}: `{command}` did not print the line the doc shows:\n  {s}\ngot:\n{output}"
    return None


# --- the tests ----------------------------------------------------------------------------------------------

def test_every_block_is_tagged_and_every_skip_has_a_reason() -> None:
    problems = []
    for b in ALL:
        if b.skip is not None and not b.skip.strip():
            problems.append(f"{b.where}: skip-test without a reason")
        if b.lang == "" and any(_COMMANDISH.match(line) for line in b.text.splitlines()):
            problems.append(f"{b.where}: an untagged block with a command: tag it sh / console (run here) or "
                            "text (a synopsis)")
    data_files()  # no file declared twice
    assert not problems, "\n".join(problems)


def test_the_checks_themselves() -> None:
    # The comment grammar: values or prose.
    assert expected_values(" 0.0104 m") == [("rounded", "0.0104")]
    assert expected_values(" 0.98965..., 0.94, 'v_bound'") == [("truncated", "0.98965"), ("rounded", "0.94"),
                                                              "v_bound"]
    assert expected_values(" a Figure; nothing global touched") is None
    assert matches(0.01043, ("rounded", "0.0104")) and not matches(0.01046, ("rounded", "0.0104"))
    assert matches(0.989654630240431, ("truncated", "0.98965")) and not matches(0.98964, ("truncated", "0.98965"))
    assert matches(830, ("rounded", "830")) and not matches(True, ("rounded", "1"))
    # An instrumented block fails on a wrong value and passes on the right one.
    ok = instrument("x = 0.25\nprint(x)  # 0.25\nx, 'a'  # 0.25, 'a'\nprint('a', x)  # 'a', 0.25\n")
    bad = instrument("x = 0.26\nprint(x)  # 0.25\n")
    env = _env()
    assert subprocess.run([sys.executable, "-c", ok], env=env, capture_output=True).returncode == 0
    assert subprocess.run([sys.executable, "-c", bad], env=env, capture_output=True).returncode != 0
    # Console blocks: commands and their shown output.
    console = Block(ROOT / "README.md", 1, "console", "$ boundtrack run x \\\n  --y\nboundtrack: error: z (...)\n",
                    None, None)
    assert shell_commands(console) == [("boundtrack run x --y", ["boundtrack: error: z (...)"])]
    assert _shown_line_regex("boundtrack: error: z (...)").search("boundtrack: error: z (anything)")


@pytest.mark.parametrize("page", EXAMPLE_PAGES, ids=[str(p.relative_to(ROOT)) for p in EXAMPLE_PAGES])
def test_the_examples_of_a_page_run_as_written(page: Path, tmp_path: Path) -> None:
    for name, text in data_files().items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text, encoding="utf-8")
    failures = []
    for block in (b for b in RUNNABLE if b.page == page):
        failure = run_python(block, tmp_path) if block.lang == "python" else run_shell(block, tmp_path)
        if failure:
            failures.append(failure)
    assert not failures, "\n\n".join(failures)

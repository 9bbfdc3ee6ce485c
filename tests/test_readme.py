"""The README's examples run as written.

Which text counts as an example, and what it must do:

- **Commands.** Every ``mwr-opt …`` command in the README: in a fenced code
  block other than ``python`` and ``toml`` (a line, or one ``&&``-separated
  part of it, that starts with ``mwr-opt``), and every inline code span outside
  the fenced blocks (in bullets, tables or paragraphs; a span may wrap over
  lines) that starts with ``mwr-opt``. A command is *complete* when it has a
  subcommand and at least one argument and no placeholder: no word in capitals
  (``PROBLEM``, ``FILE.json``, ``PATH=VALUE``, ``A B``, ``HOST``), no ``...`` or
  ``…``, no optional group (a word starting with ``[``) and no choice (``|``).
  Only complete commands are run; the others are the syntax, not examples.
- **Exit code.** 0, unless the README text right after the command (up to the
  next code span) says ``exit code 1`` or ``exit 1``: then 1.
- **Python.** Every fenced ``python`` block is executed as it stands.

Each command and each block runs once, in the process
(``mwr_opt.cli.main(shlex.split(command)[1:])``, or ``exec``), in a temporary
folder holding a copy of ``problems/`` so the files the examples write
(``margin.png``, ``hybrid.json``, ``mwr.urdf``, ...) land there. All of them
together take about 6 s, the slowest (``--strategy all`` with its figure) about
1 s, so none is marked slow; the sweep example is 10 feasibility-only points.
"""

from __future__ import annotations

import re
import shlex
import shutil
from collections.abc import Iterator
from pathlib import Path

import pytest
from conftest import REPO

from mwr_opt.cli import main

README = REPO / "README.md"

_FENCE = re.compile(r"^```([\w-]*)[^\n]*\n(.*?)^```", re.M | re.S)
_SPAN = re.compile(r"`([^`]+)`")
_PLACEHOLDER = re.compile(r"\b[A-Z][A-Z0-9_]*\b|\.\.\.|…")
_EXIT_1 = re.compile(r"\bexit(?: code)? 1\b")


def _fenced(text: str) -> list[tuple[str, str]]:
    """(language, body) of every fenced code block."""
    return [(match.group(1), match.group(2)) for match in _FENCE.finditer(text)]


def _commands(text: str) -> list[tuple[str, int]]:
    """Every ``mwr-opt`` command of the README with its expected exit code (see the docstring)."""
    found: list[tuple[str, int]] = []
    for language, body in _fenced(text):
        if language in ("python", "toml"):
            continue
        for line in body.splitlines():
            found += [(part.strip(), 0) for part in line.split("&&")]
    prose = _FENCE.sub("", text)
    for match in _SPAN.finditer(prose):
        after = prose[match.end() :].split("`", 1)[0]
        found.append((" ".join(match.group(1).split()), 1 if _EXIT_1.search(after) else 0))
    return [(command, code) for command, code in found if command.startswith("mwr-opt ")]


def _complete(command: str) -> bool:
    """Whether ``command`` is an example to run, not syntax with placeholders."""
    words = shlex.split(command)
    if len(words) < 3 or "|" in command:
        return False
    return not any(_PLACEHOLDER.search(word) or word.startswith("[") for word in words)


def _examples() -> list[tuple[str, int]]:
    examples = [item for item in _commands(README.read_text("utf-8")) if _complete(item[0])]
    return list(dict.fromkeys(examples))  # each command once


EXAMPLES = _examples()
PYTHON_BLOCKS = [
    body for language, body in _fenced(README.read_text("utf-8")) if language == "python"
]


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder with a copy of the bundled problems, shared by the examples."""
    root = tmp_path_factory.mktemp("readme")
    shutil.copytree(REPO / "problems", root / "problems")
    return root


@pytest.fixture
def inside(folder: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    monkeypatch.chdir(folder)
    yield folder


def test_the_rule_finds_the_examples_and_skips_the_syntax():
    commands = dict(_commands(README.read_text("utf-8")))
    runnable = dict(EXAMPLES)
    assert runnable["mwr-opt plan problems/paper_line.toml"] == 0  # the quickstart block
    assert runnable["mwr-opt check problems/runs_into_limit.toml"] == 1
    assert any(c.startswith("mwr-opt sweep problems/") for c in runnable)
    assert "mwr-opt compare A B [--atol-position M] [--atol-q RAD] [--json]" in commands
    skipped = set(commands) - set(runnable)
    assert all(not _complete(c) for c in skipped)
    assert any(c.startswith("mwr-opt animate SOLUTION") for c in skipped)
    assert any(c.startswith("mwr-opt view SOLUTION") for c in skipped)
    assert len(runnable) >= 9 and len(PYTHON_BLOCKS) >= 2


@pytest.mark.parametrize(("command", "code"), EXAMPLES, ids=[c for c, _ in EXAMPLES])
def test_readme_command_runs_as_written(command: str, code: int, inside: Path, capsys):
    assert main(shlex.split(command)[1:]) == code, capsys.readouterr()
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err
    if code == 0:
        assert captured.err == "", captured.err
    written = [w for w in shlex.split(command) if re.search(r"\.(png|csv|urdf|json|npz|html)$", w)]
    for name in written:
        assert (inside / name).is_file(), f"{command} did not write {name}"


@pytest.mark.parametrize(
    "block", PYTHON_BLOCKS, ids=[f"python{i}" for i in range(len(PYTHON_BLOCKS))]
)
def test_readme_python_block_runs(block: str, inside: Path, capsys):
    exec(compile(block, str(README), "exec"), {"__name__": "readme"})
    assert capsys.readouterr().out.strip()

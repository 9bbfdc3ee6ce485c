"""Packaging and tooling: --version, declared imports, the license field, tqdm.auto, the plugin."""

from __future__ import annotations

import ast
import importlib.metadata
import re
import sys
import tomllib
from typing import ClassVar

import pytest
from conftest import REPO

import mwr_opt
from mwr_opt.cli import main

pytest_plugins = ["pytester"]

PYPROJECT = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))

DISTRIBUTION_OF = {"pinocchio": "pin"}
"""Import names whose distribution importlib.metadata cannot tell (cmeel's layout)."""


def test_version_option_prints_the_package_version(capsys):
    with pytest.raises(SystemExit) as raised:
        main(["--version"])
    assert raised.value.code == 0
    assert capsys.readouterr().out == f"mwr-opt {mwr_opt.__version__}\n"
    assert mwr_opt.__version__ == PYPROJECT["project"]["version"]


def _requirement_name(requirement: str) -> tuple[str, set[str]]:
    """``"dask[distributed]>=2024.1"`` -> ("dask", {"distributed"}), names normalised."""
    match = re.match(r"\s*([A-Za-z0-9._-]+)\s*(?:\[([^\]]*)\])?", requirement)
    assert match, requirement
    extras = {_normal(extra) for extra in (match.group(2) or "").split(",") if extra.strip()}
    return _normal(match.group(1)), extras


def _normal(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower().strip()


def _imported_modules() -> set[str]:
    """Top-level names of every third-party module that mwr_opt's code imports."""
    names: set[str] = set()
    for path in (REPO / "mwr_opt").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                names |= {alias.name.split(".")[0] for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split(".")[0])
    return {name for name in names if name not in sys.stdlib_module_names and name != "mwr_opt"}


def test_every_imported_package_is_declared_in_pyproject():
    project = PYPROJECT["project"]
    requirements = [*project["dependencies"]]
    for extra in project["optional-dependencies"].values():
        requirements += extra
    declared: set[str] = set()
    for requirement in requirements:
        name, extras = _requirement_name(requirement)
        declared |= {name, *extras}  # dask[distributed] brings distributed
    distributions = importlib.metadata.packages_distributions()
    undeclared = {}
    for module in sorted(_imported_modules()):
        names = distributions.get(module) or [DISTRIBUTION_OF.get(module, module)]
        if not {_normal(name) for name in names} & declared:
            undeclared[module] = names
    assert undeclared == {}, "imported in mwr_opt but not declared in pyproject.toml"


def test_license_is_an_spdx_expression_with_a_setuptools_that_reads_it():
    assert PYPROJECT["project"]["license"] == "BSD-3-Clause"  # not the deprecated table
    (setuptools,) = [r for r in PYPROJECT["build-system"]["requires"] if r.startswith("setuptools")]
    minimum = re.fullmatch(r"setuptools>=(\d+)(?:\.\d+)*", setuptools)
    assert minimum and int(minimum.group(1)) >= 77  # PEP 639 license expressions


class _FakeBar:
    """Stands in for tqdm.auto.tqdm: records how it was made."""

    made: ClassVar[list[dict]] = []

    def __init__(self, *args, **kwargs) -> None:
        _FakeBar.made.append(kwargs)
        self.n = 0

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        pass

    def update(self, count: float) -> None:
        self.n += count

    def set_postfix_str(self, *args, **kwargs) -> None:
        pass

    def close(self) -> None:
        pass


def test_sweep_progress_bar_is_tqdm_auto(monkeypatch):
    """tqdm.auto: a widget in Jupyter (std tqdm there writes to a stderr that is no TTY)."""
    from mwr_opt.sweeps import run

    monkeypatch.setattr("tqdm.auto.tqdm", _FakeBar)
    _FakeBar.made.clear()
    bar = run._progress_bar(10, 2, True)
    bar(failed=0, infeasible=0)
    bar.close()
    assert [made["total"] for made in _FakeBar.made] == [10]


def test_animate_progress_bar_is_tqdm_auto(monkeypatch):
    from mwr_opt.commands import animate

    monkeypatch.setattr("tqdm.auto.tqdm", _FakeBar)
    _FakeBar.made.clear()
    with animate._progress_bar(8, enabled=True) as update:
        assert update is not None
        update(0.5)
    assert [made["total"] for made in _FakeBar.made] == [8]


PINNED_TEST = """
from mwr_opt.solution import load_solution


def test_pin(golden_solution):
    golden_solution("pinned", load_solution({source!r}))
"""


def test_a_golden_mismatch_shows_the_test_line_not_the_plugin(pytester: pytest.Pytester):
    golden = REPO / "tests" / "golden"
    pytester.makepyfile(test_pin=PINNED_TEST.format(source=str(golden / "paper_line.npz")))
    # in a subprocess: pinocchio does not survive pytester's in-process module reset
    pytester.runpytest_subprocess("--update-golden").assert_outcomes(passed=1)
    pytester.makepyfile(test_pin=PINNED_TEST.format(source=str(golden / "vertical_seam.npz")))
    changed = pytester.runpytest_subprocess()
    changed.assert_outcomes(failed=1)
    output = changed.stdout.str()
    assert 'golden_solution("pinned", load_solution(' in output  # the test's own line
    assert "pytest_plugin.py" not in output and "raise SolutionMismatch(" not in output

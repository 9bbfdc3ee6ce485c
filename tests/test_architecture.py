"""The architecture docs/design.md describes: the import graph, one Solution per plan,
provenance-only metadata, validated problems, and no reference outside the repository."""

from __future__ import annotations

import ast
import dataclasses
import re

import numpy as np
import pytest
from conftest import PROBLEM_FILES, REPO

from mwr_opt import solution as solution_module
from mwr_opt.errors import ProblemError
from mwr_opt.path import seam_path
from mwr_opt.problem import STRATEGIES, load_problem
from mwr_opt.robot import contract_points, contract_tool_rotation
from mwr_opt.strategies import plan

PACKAGE = REPO / "mwr_opt"
DESIGN = REPO / "docs" / "design.md"


def _module_name(path) -> str:
    parts = path.relative_to(REPO).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path) -> set[str]:
    """The mwr_opt modules a file imports (anywhere in it), without the prefix."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if node.module == "mwr_opt":
                for alias in node.names:
                    is_module = (PACKAGE / f"{alias.name}.py").exists() or (
                        PACKAGE / alias.name
                    ).is_dir()
                    found.add(alias.name if is_module else "mwr_opt")
            elif node.module.startswith("mwr_opt."):
                found.add(node.module.removeprefix("mwr_opt."))
        elif isinstance(node, ast.Import):
            found.update(
                alias.name.removeprefix("mwr_opt.")
                for alias in node.names
                if alias.name.startswith("mwr_opt.")
            )
    return found


def _allowed() -> dict[str, set[str]]:
    """The module table of docs/design.md: module → the modules it may import."""
    rows = re.findall(r"^\| `([\w.]+)` \| [^|]+ \| ([^|]+) \|$", DESIGN.read_text("utf-8"), re.M)
    table = {}
    for module, allowed in rows:
        names = set() if "(none)" in allowed else {n.strip() for n in allowed.split(",")}
        table[module] = names
    return table


def test_every_module_has_a_row_in_the_design_document():
    table = _allowed()
    modules = {_module_name(p).removeprefix("mwr_opt.") for p in PACKAGE.rglob("*.py")}
    modules = {"mwr_opt" if m == "mwr_opt" else m for m in modules}
    assert modules - set(table) == set(), "modules without a row in docs/design.md"
    assert set(table) - modules == set(), "rows in docs/design.md for modules that do not exist"


def test_the_import_graph_agrees_with_the_design_document():
    table = _allowed()
    forbidden = []
    for path in sorted(PACKAGE.rglob("*.py")):
        module = _module_name(path).removeprefix("mwr_opt.")
        for imported in sorted(_imports(path) - {module}):
            if imported not in table.get(module, set()):
                forbidden.append(f"{module} imports {imported}")
    assert forbidden == [], "imports docs/design.md does not allow: " + "; ".join(forbidden)


def test_the_import_check_sees_a_forbidden_edge(tmp_path):
    """The walk finds imports inside functions too (a check that cannot fail is no check)."""
    path = tmp_path / "example.py"
    path.write_text("def f():\n    from mwr_opt.cli import main\n    import mwr_opt.plots\n")
    assert _imports(path) == {"cli", "plots"}


def test_no_file_of_the_project_refers_to_files_outside_the_repository():
    # the names are assembled so that this file does not contain them itself
    shared = "shared"
    pattern = re.compile("DESIGN" + r"\.md|\.\./" + shared + "|/work/" + shared)
    offenders = []
    for path in REPO.rglob("*"):
        if (
            path.is_file()
            and path.suffix in {".py", ".md", ".toml", ".ipynb", ".txt", ".cfg"}
            and not {".git", ".venv", "build"} & set(path.relative_to(REPO).parts)
        ):
            text = path.read_text(encoding="utf-8", errors="replace")
            if pattern.search(text):
                offenders.append(str(path.relative_to(REPO)))
    assert offenders == []


@pytest.mark.parametrize("strategy", STRATEGIES)
@pytest.mark.parametrize("name", ["paper_line", "runs_into_limit"])
def test_plan_builds_one_solution(monkeypatch, strategy: str, name: str):
    """The step loops once built a whole Solution each, 3–8 per optimal plan."""
    built = []
    original = solution_module.Solution.__init__

    def counting(self, *args, **kwargs):
        built.append(1)
        original(self, *args, **kwargs)

    monkeypatch.setattr(solution_module.Solution, "__init__", counting)
    plan(load_problem(REPO / "problems" / f"{name}.toml"), strategy)
    assert len(built) == 1


@pytest.mark.parametrize("strategy", STRATEGIES)
def test_metadata_is_provenance_only(strategy: str):
    solution = plan(load_problem(REPO / "problems" / "paper_line.toml"), strategy)
    assert set(solution.metadata) == {
        "package_version", "source", "problem_hash", "strategy", "solver_settings",
    }  # fmt: skip
    optimal = strategy == "optimal"
    for part in ("weld", "nlp", "retimed", "servo"):
        assert (getattr(solution, part) is not None) == optimal


@pytest.mark.parametrize("path", PROBLEM_FILES, ids=[p.stem for p in PROBLEM_FILES])
def test_the_line_path_is_the_paper_form_of_the_seam(path):
    """Independent of the path module: the start TCP by the contract FK, the velocity's
    direction, the seam's length, the start's tool orientation held."""
    problem = load_problem(path)
    line = seam_path(problem)
    start = contract_points(problem.geometry, problem.start_q)["tcp"]
    velocity = problem.seam.velocity
    speed = float(np.sqrt(velocity @ velocity))
    s = np.linspace(0.0, line.length, 7)
    np.testing.assert_allclose(line.length, speed * problem.seam.duration, rtol=1e-15)
    np.testing.assert_allclose(
        line.position(s), start + np.outer(s, velocity / speed), rtol=0, atol=1e-15
    )
    np.testing.assert_allclose(line.tangent(s), np.tile(velocity / speed, (7, 1)), atol=1e-16)
    held = contract_tool_rotation(problem.start_q)
    np.testing.assert_allclose(line.rotation(s), np.broadcast_to(held, (7, 3, 3)), atol=0)
    np.testing.assert_allclose(line.direction(s), np.tile(held[:, 2], (7, 1)), atol=0)
    assert np.all(line.direction_rate(s) == 0) and line.orientation == "hold"


def test_a_problem_changed_by_dataclasses_replace_is_validated():
    problem = load_problem(REPO / "problems" / "paper_line.toml")
    bad_seam = dataclasses.replace(problem.seam, velocity=np.array([np.nan, 0.0, 0.0]))
    with pytest.raises(ProblemError, match=r"seam\.velocity\[0\] = nan"):
        dataclasses.replace(problem, seam=bad_seam)
    with pytest.raises(ProblemError, match=r"planner\.step = 0\.0"):
        dataclasses.replace(problem, planner=dataclasses.replace(problem.planner, step=0.0))
    with pytest.raises(ProblemError, match="Problem whose parts"):
        dataclasses.replace(problem, seam="a line")
    fine = dataclasses.replace(problem, start_q=[0.0, 0.0, -np.pi / 3, np.pi / 3, 0.0, 0.0])
    assert isinstance(fine.start_q, np.ndarray) and not fine.start_q.flags.writeable
    assert fine == problem


def test_problems_compare_and_hash_by_value():
    path = REPO / "problems" / "paper_line.toml"
    a, b = load_problem(path), load_problem(path)
    assert a == b and hash(a) == hash(b) and len({a, b}) == 1
    changed = a.with_values({"limits.velocity[3]": 0.3})
    assert changed != a and changed.limits != a.limits and changed.geometry == a.geometry
    assert a.with_values({"limits.velocity[3]": float(a.limits.velocity_max[3])}) == a

"""The URDF of the MWR: Pinocchio and yourdfpy read it back as the contract robot.

References, independent of the URDF: the contract of docs/design.md (``contract_points``,
``contract_tool_rotation``) for FK, and the programmatic Pinocchio model
(``RobotModel.tcp_jacobian``) for the TCP Jacobian.
"""

from __future__ import annotations

import io
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml
import yourdfpy
from conftest import PROBLEM_FILES, REPO, random_configurations
from hypothesis import given, settings
from hypothesis import strategies as st

from mwr_opt.cli import EXIT_INVALID, EXIT_OK, main
from mwr_opt.coordinates import JOINT_NAMES
from mwr_opt.errors import InputError, MwrError, ProblemError
from mwr_opt.problem import Geometry, Problem, load_problem, with_values
from mwr_opt.robot import RobotModel, contract_points, contract_tool_rotation
from mwr_opt.urdf import (
    EFFORT_PLACEHOLDER,
    LINK_NAMES,
    TCP_LINK,
    URDFError,
    joint_limits_path,
    joint_limits_yaml,
    urdf_text,
    write_urdf,
)

PAPER = str(REPO / "problems" / "paper_line.toml")
TOLERANCE = 1e-12
OFFSET_CHANGES = {
    "robot.a1": 0.25,
    "robot.a2": 0.45,
    "robot.a3": 0.30,
    "robot.d5": 0.15,
    "robot.base_offset": [0.12, -0.07, 0.31],
}
"""The paper problem on a robot with other lengths and a nonzero base offset [m]."""

CASES = [*(path.stem for path in PROBLEM_FILES), "paper_line_base_offset"]


def _problem(case: str) -> Problem:
    if case == "paper_line_base_offset":
        return with_values(load_problem(PAPER), OFFSET_CHANGES)
    return load_problem(REPO / "problems" / f"{case}.toml")


@pytest.fixture(params=CASES)
def problem(request: pytest.FixtureRequest) -> Problem:
    """Each bundled problem, and the paper problem with a base offset."""
    return _problem(request.param)


def test_offset_case_has_a_base_offset():
    assert any(_problem("paper_line_base_offset").geometry.base_offset)


# --------------------------------------------------------------------------- Pinocchio


def _worst_deviations(geometry: Geometry, text: str, q_rows: np.ndarray) -> tuple[float, float]:
    """Largest |FK - contract| (position [m] and rotation entries) and |J - reference|."""
    model = pin.buildModelFromXML(text)
    data = model.createData()
    frame = model.getFrameId(TCP_LINK, pin.FrameType.BODY)
    reference = RobotModel(geometry)
    fk = jacobian = 0.0
    for q in q_rows:
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        pose = data.oMf[frame]
        fk = max(
            fk,
            np.abs(pose.translation - contract_points(geometry, q)["tcp"]).max(),
            np.abs(pose.rotation - contract_tool_rotation(q)).max(),
        )
        found = pin.getFrameJacobian(model, data, frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        jacobian = max(jacobian, np.abs(found - reference.tcp_jacobian(q)).max())
    return fk, jacobian


def test_pinocchio_from_urdf_is_the_contract_robot(problem):
    rng = np.random.default_rng(7)
    text = urdf_text(problem.geometry, problem.limits)
    fk, jacobian = _worst_deviations(problem.geometry, text, random_configurations(rng, 200))
    assert fk < TOLERANCE
    assert jacobian < TOLERANCE


lengths = st.floats(0.01, 3.0)
offsets = st.floats(-2.0, 2.0)


@settings(max_examples=40, deadline=None)
@given(
    a1=lengths,
    a2=lengths,
    a3=lengths,
    d5=lengths,
    offset=st.tuples(offsets, offsets, offsets),
    seed=st.integers(0, 2**32 - 1),
)
def test_pinocchio_from_urdf_is_the_contract_robot_for_any_geometry(a1, a2, a3, d5, offset, seed):
    geometry = Geometry(a1=a1, a2=a2, a3=a3, d5=d5, base_offset=offset)
    limits = load_problem(PAPER).limits
    rng = np.random.default_rng(seed)
    q_rows = random_configurations(rng, 20)
    fk, jacobian = _worst_deviations(geometry, urdf_text(geometry, limits), q_rows)
    scale = max(1.0, a1 + a2 + a3 + d5 + sum(map(abs, offset)) + np.abs(q_rows[:, 0]).max())
    assert fk < TOLERANCE * scale
    assert jacobian < TOLERANCE * scale


def test_pinocchio_reads_joint_names_and_limits(problem):
    model = pin.buildModelFromXML(urdf_text(problem.geometry, problem.limits))
    limits = problem.limits
    assert tuple(model.names) == ("universe", *JOINT_NAMES)
    assert model.nq == model.nv == 6
    np.testing.assert_array_equal(model.lowerPositionLimit, limits.position_min)
    np.testing.assert_array_equal(model.upperPositionLimit, limits.position_max)
    expected = np.minimum(np.abs(limits.velocity_min), limits.velocity_max)
    np.testing.assert_array_equal(model.velocityLimit, expected)
    np.testing.assert_array_equal(model.effortLimit, np.full(6, EFFORT_PLACEHOLDER))


# --------------------------------------------------------------------------- yourdfpy


def _expected_axes() -> list[list[float]]:
    """Each joint's axis in its own frame: y, z, then the arm-plane normal thrice, the torch."""
    return [[0, 1, 0], [0, 0, 1], [0, 1, 0], [0, 1, 0], [0, 1, 0], [0, 0, 1]]


def test_yourdfpy_loads_joints_links_and_limits(problem, tmp_path: Path):
    (path,) = write_urdf(problem, tmp_path / "mwr.urdf")
    robot = yourdfpy.URDF.load(str(path))
    assert robot.validate(), robot.errors
    assert tuple(robot.actuated_joint_names) == JOINT_NAMES
    assert robot.base_link == "world"
    assert set(robot.link_map) == {*LINK_NAMES, TCP_LINK}
    joints = [robot.joint_map[name] for name in JOINT_NAMES]
    assert [joint.type for joint in joints] == ["prismatic", *["revolute"] * 5]
    assert [[joint.parent, joint.child] for joint in joints] == [
        [LINK_NAMES[i], LINK_NAMES[i + 1]] for i in range(6)
    ]
    np.testing.assert_array_equal([joint.axis for joint in joints], _expected_axes())
    limits = problem.limits
    np.testing.assert_array_equal([j.limit.lower for j in joints], limits.position_min)
    np.testing.assert_array_equal([j.limit.upper for j in joints], limits.position_max)
    np.testing.assert_array_equal(
        [j.limit.velocity for j in joints],
        np.minimum(np.abs(limits.velocity_min), limits.velocity_max),
    )
    assert [j.limit.effort for j in joints] == [EFFORT_PLACEHOLDER] * 6
    tcp = robot.joint_map["tcp_joint"]
    assert (tcp.type, tcp.parent, tcp.child) == ("fixed", "link5", TCP_LINK)


def test_yourdfpy_forward_kinematics_is_the_contract(problem):
    rng = np.random.default_rng(7)
    robot = yourdfpy.URDF.load(io.StringIO(urdf_text(problem.geometry, problem.limits)))
    worst = 0.0
    for q in random_configurations(rng, 200):
        robot.update_cfg(q)
        pose = robot.get_transform(TCP_LINK, "world")
        worst = max(
            worst,
            np.abs(pose[:3, 3] - contract_points(problem.geometry, q)["tcp"]).max(),
            np.abs(pose[:3, :3] - contract_tool_rotation(q)).max(),
        )
    assert worst < TOLERANCE


def test_visuals_have_shapes_and_colours():
    problem = load_problem(PAPER)
    robot = yourdfpy.URDF.load(io.StringIO(urdf_text(problem.geometry, problem.limits)))
    colours = {material.name: material.color.rgba for material in robot.robot.materials}
    assert len(colours) == 4
    assert all(len(rgba) == 4 and 0 <= min(rgba) <= max(rgba) <= 1 for rgba in colours.values())
    shapes = {}
    for name in LINK_NAMES[1:]:
        (visual,) = robot.link_map[name].visuals
        geometry = visual.geometry
        shapes[name] = next(k for k in ("box", "cylinder", "sphere") if getattr(geometry, k))
        assert visual.material is not None and visual.material.name in colours
    assert shapes == {
        "vehicle": "box",
        "link1": "cylinder",
        "link2": "cylinder",
        "link3": "cylinder",
        "link4": "sphere",
        "link5": "cylinder",
    }
    g = problem.geometry
    lengths = [robot.link_map[f"link{i}"].visuals[0].geometry.cylinder.length for i in (1, 2, 3, 5)]
    assert lengths == [g.a1, g.a2, g.a3, g.d5]


# --------------------------------------------------------------------------- limits


def _asymmetric() -> Problem:
    return with_values(
        load_problem(PAPER), {"limits.velocity_min[0]": -0.01, "limits.velocity_max[3]": 0.2}
    )


def test_velocity_limit_is_the_smaller_bound_of_an_asymmetric_problem():
    problem = _asymmetric()
    limits = problem.limits
    assert limits.velocity_min[0] == -0.01 and limits.velocity_max[0] == 0.05
    assert limits.velocity_min[3] == -0.5 and limits.velocity_max[3] == 0.2
    robot = yourdfpy.URDF.load(io.StringIO(urdf_text(problem.geometry, limits)))
    written = [robot.joint_map[name].limit.velocity for name in JOINT_NAMES]
    assert written == [0.01, 0.5, 0.5, 0.2, 0.5, 0.5]
    data = yaml.safe_load(joint_limits_yaml(limits))["joint_limits"]
    assert [data[name]["max_velocity"] for name in JOINT_NAMES] == written


def test_velocity_comments_and_header_say_how_limits_were_made():
    text = urdf_text(_asymmetric().geometry, _asymmetric().limits)
    root = ET.fromstring(text, parser=ET.XMLParser(target=ET.TreeBuilder(insert_comments=True)))
    comments = [node.text or "" for node in root if node.tag is ET.Comment]
    assert "min(|velocity_min|, velocity_max)" in comments[0]
    assert f"placeholder, {EFFORT_PLACEHOLDER!r}" in comments[0]
    assert any("y: problem velocity [-0.01, 0.05] m/s" in c and "= 0.01 m/s" in c for c in comments)
    assert any("theta3: problem velocity [-0.5, 0.2] rad/s" in c for c in comments)


@pytest.mark.parametrize("low, high", [(0.01, 0.05), (-0.05, -0.01), (0.0, 0.05)])
def test_velocity_bounds_excluding_zero_give_zero(low, high):
    changes = {"limits.velocity_min[0]": low, "limits.velocity_max[0]": high}
    problem = with_values(load_problem(PAPER), changes)
    model = pin.buildModelFromXML(urdf_text(problem.geometry, problem.limits))
    assert model.velocityLimit[0] == 0.0
    assert model.velocityLimit[1] == 0.5


def test_joint_limits_yaml_has_the_problem_values(tmp_path: Path):
    problem = _asymmetric()
    paths = write_urdf(problem, tmp_path / "robot.urdf", limits_yaml=True)
    assert paths == [tmp_path / "robot.urdf", tmp_path / "robot.joint_limits.yaml"]
    assert joint_limits_path(tmp_path / "robot.urdf") == paths[1]
    data = yaml.safe_load(paths[1].read_text(encoding="utf-8"))
    assert list(data) == ["joint_limits"]
    entries = data["joint_limits"]
    assert tuple(entries) == JOINT_NAMES
    limits = problem.limits
    for i, name in enumerate(JOINT_NAMES):
        assert entries[name] == {
            "has_position_limits": True,
            "min_position": limits.position_min[i],
            "max_position": limits.position_max[i],
            "has_velocity_limits": True,
            "max_velocity": min(abs(limits.velocity_min[i]), limits.velocity_max[i]),
            "has_acceleration_limits": True,
            "max_acceleration": limits.acceleration[i],
            "has_jerk_limits": True,
            "max_jerk": limits.jerk[i],
            "has_effort_limits": False,
        }
    assert paths[1].read_text(encoding="utf-8").startswith("# ")


# --------------------------------------------------------------------------- API errors


def test_urdf_text_rejects_bad_arguments():
    problem = load_problem(PAPER)
    with pytest.raises(InputError, match="geometry"):
        urdf_text("robot", problem.limits)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="limits"):
        urdf_text(problem.geometry, None)  # type: ignore[arg-type]
    for name in ("", " ", "a\nb", 3):
        with pytest.raises(InputError, match="name"):
            urdf_text(problem.geometry, problem.limits, name=name)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="problem"):
        write_urdf(problem.geometry, "mwr.urdf")  # type: ignore[arg-type]


def test_robot_name_is_escaped():
    problem = load_problem(PAPER)
    text = urdf_text(problem.geometry, problem.limits, name='a<b & "c"')
    assert ET.fromstring(text).get("name") == 'a<b & "c"'


@pytest.mark.parametrize(
    "name, match",
    [("mwr.xml", "unknown robot description file type '.xml'"), ("none/mwr.urdf", "folder")],
)
def test_bad_path_is_a_urdf_error_and_writes_nothing(tmp_path: Path, name, match):
    with pytest.raises(URDFError, match=match) as caught:
        write_urdf(load_problem(PAPER), tmp_path / name, limits_yaml=True)
    assert isinstance(caught.value, MwrError)
    assert "\n" not in str(caught.value)
    assert list(tmp_path.iterdir()) == []


def test_failed_write_leaves_old_files_and_no_temporary(tmp_path: Path, monkeypatch):
    path = tmp_path / "mwr.urdf"
    path.write_text("old", encoding="utf-8")

    def full_disk(source, target):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr("mwr_opt.files.os.replace", full_disk)
    with pytest.raises(URDFError, match="No space left on device"):
        write_urdf(load_problem(PAPER), path, limits_yaml=True)
    assert path.read_text(encoding="utf-8") == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["mwr.urdf"]


def test_error_while_writing_leaves_no_temporary(tmp_path: Path, monkeypatch):
    def failing_write(text: str, handle: object) -> None:
        raise OSError(5, "Input/output error")

    monkeypatch.setattr("mwr_opt.urdf._write_text", failing_write)
    with pytest.raises(URDFError, match="writing failed"):
        write_urdf(load_problem(PAPER), tmp_path / "mwr.urdf", limits_yaml=True)
    assert list(tmp_path.iterdir()) == []


def test_written_file_is_readable_by_others(tmp_path: Path):
    (path,) = write_urdf(load_problem(PAPER), tmp_path / "mwr.urdf")
    mask = os.umask(0o022)
    os.umask(mask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~mask


# --------------------------------------------------------------------------- CLI


def test_cli_writes_the_urdf(tmp_path: Path, capsys):
    out = tmp_path / "mwr.urdf"
    assert main(["urdf", PAPER, "--out", str(out)]) == EXIT_OK
    assert f"saved     URDF: {out}" in capsys.readouterr().out
    assert out.read_text(encoding="utf-8") == urdf_text(
        load_problem(PAPER).geometry, load_problem(PAPER).limits
    )
    assert [p.name for p in tmp_path.iterdir()] == ["mwr.urdf"]


def test_cli_limits_writes_the_joint_limits_file(tmp_path: Path, capsys):
    out = tmp_path / "mwr.urdf"
    assert main(["urdf", PAPER, "--out", str(out), "--limits"]) == EXIT_OK
    printed = capsys.readouterr().out
    yaml_path = tmp_path / "mwr.joint_limits.yaml"
    assert f"saved     joint limits: {yaml_path}" in printed
    assert yaml.safe_load(yaml_path.read_text(encoding="utf-8")) == yaml.safe_load(
        joint_limits_yaml(load_problem(PAPER).limits)
    )


@pytest.mark.parametrize(
    "out, problem",
    [("mwr.txt", PAPER), ("missing/mwr.urdf", PAPER), ("mwr.urdf", "none.toml")],
    ids=["bad suffix", "missing folder", "missing problem"],
)
def test_cli_bad_input_exits_2_with_one_line_and_no_file(tmp_path: Path, capsys, out, problem):
    problem_path = problem if problem == PAPER else str(tmp_path / problem)
    code = main(["urdf", problem_path, "--out", str(tmp_path / out), "--limits"])
    assert code == EXIT_INVALID
    err = capsys.readouterr().err.strip()
    assert err.startswith("mwr-opt urdf: error: ")
    assert "\n" not in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


def test_subcommand_imports_nothing_heavy():
    code = (
        "import sys, argparse; import mwr_opt.commands.urdf as c; "
        "c.add_parser(argparse.ArgumentParser().add_subparsers()); "
        "print(sorted(m for m in ('pinocchio', 'yaml', 'mwr_opt.urdf') if m in sys.modules))"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "[]"


def test_effort_limits_from_the_problem_go_into_the_urdf_and_the_limits_file(tmp_path):
    """limits.effort [N, N·m] where given (the contract), read back by Pinocchio and YAML."""
    effort = [800.0, 120.0, 150.0, 90.0, 40.0, 10.0]
    problem = with_values(load_problem(PAPER), {"limits.effort": effort})
    assert problem.limits.effort.tolist() == effort
    from mwr_opt.fingerprint import problem_hash

    assert problem_hash(problem) != problem_hash(load_problem(PAPER))  # hashed where given
    written = write_urdf(problem, tmp_path / "mwr.urdf", limits_yaml=True)
    model = pin.buildModelFromUrdf(str(written[0]))
    np.testing.assert_array_equal(model.effortLimit, effort)
    assert "placeholder" not in written[0].read_text()
    entries = yaml.safe_load(written[1].read_text())["joint_limits"]
    assert [entries[j]["has_effort_limits"] for j in JOINT_NAMES] == [True] * 6
    assert [entries[j]["max_effort"] for j in JOINT_NAMES] == effort
    plain = yaml.safe_load(joint_limits_yaml(load_problem(PAPER).limits))["joint_limits"]
    assert all(not entry["has_effort_limits"] for entry in plain.values())
    assert all("max_effort" not in entry for entry in plain.values())


@pytest.mark.parametrize("bad", [[1.0] * 5, [1.0, 1.0, 1.0, 1.0, 1.0, -2.0], [0.0] * 6])
def test_effort_limits_must_be_six_positive_numbers(bad):
    with pytest.raises(ProblemError, match=r"limits\.effort"):
        with_values(load_problem(PAPER), {"limits.effort": bad})


def test_the_planner_refuses_to_be_set_an_effort_it_does_not_read(tmp_path, capsys):
    text = Path(PAPER).read_text().replace("[limits]\n", "[limits]\neffort = [9, 9, 9, 9, 9, 9]\n")
    problem = tmp_path / "with_effort.toml"
    problem.write_text(text)
    assert load_problem(problem).limits.effort.tolist() == [9.0] * 6
    code = main(["plan", str(problem), "--quiet", "--set", "limits.effort[0]=500"])
    assert code == EXIT_INVALID
    assert "only the URDF" in capsys.readouterr().err
    code = main(["plan", PAPER, "--quiet", "--set", "limits.effort[0]=500"])
    assert code == EXIT_INVALID  # the paper problem gives none to change
    assert "limits.effort as a whole" in capsys.readouterr().err

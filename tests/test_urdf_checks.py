"""URDF faults named at load time (scara_pin.urdf_checks), and the mimic decision.

Each URDF below breaks one thing; the error must be the project's, name the joint or link
and say what was expected -- not urdfdom's lines on stderr, nor a divergence or a solver
failure at t = 0.001 s later on.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest

from scara_pin import ModelError, RobotModel, ScaraPinError, URDFError
from scara_pin.app.cli import main

INERTIA = '<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/>'


def link(name: str, mass: float | None = 1.0, inertia: str = INERTIA) -> str:
    if mass is None:
        return f'<link name="{name}"/>'
    return (f'<link name="{name}"><inertial><origin xyz="0.1 0 0"/><mass value="{mass}"/>'
            f"{inertia}</inertial></link>")


def joint(name: str, parent: str, child: str, *, kind: str = "revolute", axis: str = "0 0 1",
          lower: str = "-1", upper: str = "1", extra: str = "") -> str:
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/>'
            f'<child link="{child}"/><origin xyz="0.2 0 0"/><axis xyz="{axis}"/>'
            f'<limit lower="{lower}" upper="{upper}" effort="10" velocity="1"/>{extra}</joint>')


def robot(*parts: str) -> str:
    return '<robot name="r">' + "".join(parts) + "</robot>"


TWO = (link("base", None), link("l1"), link("l2"))


def two_joints(j2: str) -> str:
    return robot(*TWO, joint("j1", "base", "l1"), j2)


def test_a_good_two_joint_urdf_loads():
    model = RobotModel.from_urdf(two_joints(joint("j2", "l1", "l2")))
    assert model.joint_names == ("j1", "j2")
    assert np.all(np.diag(model.mass_matrix(np.zeros(2))) > 0)


@pytest.mark.parametrize(("xml", "error", "words"), [
    (robot(link("base", None), link("l1"), joint("j1", "base", "l1"),
           joint("j2", "l1", "nope")),
     URDFError, ["joint 'j2'", "child link 'nope'", "does not define"]),
    (robot(link("base", None), link("l1"), joint("j1", "ghost", "l1")),
     URDFError, ["joint 'j1'", "parent link 'ghost'"]),
    (robot(*TWO, joint("j1", "base", "l1")),
     URDFError, ["2 root links", "'base'", "'l2'", "one tree"]),
    (robot(link("a"), link("b"), joint("j1", "a", "b"), joint("j2", "b", "a")),
     URDFError, ["cycle"]),
    (robot(*TWO, joint("j1", "base", "l1"), joint("j2", "base", "l1")),
     URDFError, ["link 'l1' is the child of two joints", "'j1'", "'j2'"]),
    (robot(link("base", None), link("base"), joint("j1", "base", "base")),
     URDFError, ["link 'base' is defined twice"]),
    (two_joints(joint("j2", "l1", "l2", extra='<mimic joint="j1" multiplier="2"/>')),
     URDFError, ["joint 'j2' mimics joint 'j1'", "mimic=\"independent\"", "type=\"fixed\""]),
    (two_joints(joint("j2", "l1", "l2", lower="1", upper="-1")),
     URDFError, ["joint 'j2'", 'lower="1" upper="-1"', "lower <= upper"]),
    (two_joints(joint("j2", "l1", "l2", lower="nan")),
     URDFError, ["joint 'j2'", "two finite numbers"]),
    (two_joints(joint("j2", "l1", "l2", lower="low")),
     URDFError, ["joint 'j2'", "expected numbers"]),
    (two_joints(joint("j2", "l1", "l2", axis="0 0 0")),
     ModelError, ["joint 'j2'", "zero axis", "non-zero direction"]),
    (two_joints(joint("j2", "l1", "l2", axis="0 1")),
     ModelError, ["joint 'j2'", "three finite numbers"]),
    (two_joints(joint("j2", "l1", "l2", kind="prismatic", axis="0 0 0")),
     ModelError, ["joint 'j2'", "zero axis"]),
    (two_joints(joint("j2", "l1", "l2", kind="hinge")),
     URDFError, ["joint 'j2' has type 'hinge'", "continuous"]),
    (two_joints(joint("j2", "l1", "l2").replace(' type="revolute"', "")),
     URDFError, ["joint 'j2' has type None"]),
    (two_joints(joint("j2", "l1", "l2").replace(
        '<limit lower="-1" upper="1" effort="10" velocity="1"/>', "")),
     URDFError, ["joint 'j2' is revolute but has no <limit", 'type="continuous"']),
    (two_joints(joint("j2", "l1", "l2", kind="prismatic").replace(
        '<limit lower="-1" upper="1" effort="10" velocity="1"/>', "")),
     URDFError, ["joint 'j2' is prismatic but has no <limit"]),
    (two_joints(joint("j2", "l1", "l2").replace(' effort="10"', "")),
     URDFError, ["joint 'j2' has a <limit> without effort"]),
    (two_joints(joint("j2", "l1", "l2").replace(' velocity="1"', ' velocity="-1"')),
     URDFError, ["joint 'j2' has <limit velocity='-1'>", "a finite number >= 0"]),
    (two_joints(joint("j2", "l1", "l2").replace('<origin xyz="0.2 0 0"/>',
                                                '<origin xyz="0.2 0"/>')),
     URDFError, ["joint 'j2' has <origin xyz='0.2 0'>", "three finite numbers"]),
])
def test_each_fault_is_named(xml, error, words):
    with pytest.raises(error) as err:
        RobotModel.from_urdf(xml)
    for w in words:
        assert w in str(err.value)


def test_the_checks_also_guard_the_constructor_and_overrides():
    xml = two_joints(joint("j2", "l1", "l2", lower="1", upper="-1"))
    with pytest.raises(URDFError, match="lower <= upper"):
        RobotModel(xml)
    good = RobotModel.from_urdf(two_joints(joint("j2", "l1", "l2")))
    with pytest.raises(URDFError, match=r"joint 'j2'.*lower <= upper"):
        good.with_overrides({"j2.limit.lower": 2.0})


def test_a_joint_that_moves_no_mass_is_a_load_time_error():
    massless = link("l2", 0.0, '<inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/>')
    xml = robot(link("base", None), link("l1"), massless, joint("j1", "base", "l1"),
                joint("j2", "l1", "l2"))
    with pytest.raises(ModelError) as err:
        RobotModel.from_urdf(xml)
    text = str(err.value)
    assert "joint 'j2'" in text and "'l2'" in text and "singular" in text
    # a link without an <inertial> at all is massless too
    xml = robot(link("base", None), link("l1"), link("l2", None), joint("j1", "base", "l1"),
                joint("j2", "l1", "l2"))
    with pytest.raises(ModelError, match="joint 'j2'"):
        RobotModel.from_urdf(xml)


def test_a_point_mass_on_a_revolute_axis_moves_no_inertia():
    """Mass, but none of it off the axis and no inertia about it: still singular."""
    on_axis = ('<link name="l2"><inertial><origin xyz="0 0 0"/><mass value="1"/>'
               '<inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/></inertial></link>')
    xml = robot(link("base", None), link("l1"), on_axis, joint("j1", "base", "l1"),
                joint("j2", "l1", "l2"))
    with pytest.raises(ModelError, match=r"joint 'j2' moves 'l2'"):
        RobotModel.from_urdf(xml)
    # the same link on a prismatic joint moves its mass: accepted
    xml = robot(link("base", None), link("l1"), on_axis, joint("j1", "base", "l1"),
                joint("j2", "l1", "l2", kind="prismatic"))
    assert RobotModel.from_urdf(xml).nv == 2


def test_the_scara_massless_intermediate_link_is_fine():
    """Table I's link 3 split over a massless body behind q3 and m3 behind d1."""
    model = RobotModel.scara()
    assert model.nv == 4


def test_mimic_joints_are_refused_unless_asked_for():
    xml = two_joints(joint("j2", "l1", "l2", extra='<mimic joint="j1"/>'))
    with pytest.raises(URDFError, match="mimics"):
        RobotModel.from_urdf(xml)
    model = RobotModel.from_urdf(xml, mimic="independent")
    assert model.joint_names == ("j1", "j2") and model.nv == 2
    # kept through further overrides and through a result's robot description
    assert model.with_overrides({"l2.mass": 2.0}).mimic == "independent"
    with pytest.raises(URDFError, match="mimic='nonsense'"):
        RobotModel.from_urdf(xml, mimic="nonsense")


def test_the_panda_needs_its_mimic_finger_made_independent():
    with pytest.raises(URDFError, match="panda_finger_joint2' mimics"):
        RobotModel.from_example_robot_data("panda")
    assert RobotModel.from_example_robot_data("panda", mimic="independent").nv == 9


def test_a_scenario_says_mimic_independent(tmp_path, capsys):
    (tmp_path / "arm.urdf").write_text(two_joints(
        joint("j2", "l1", "l2", extra='<mimic joint="j1"/>')))
    toml = textwrap.dedent("""
        name = "m"
        duration = 0.05
        dt = 1e-3
        [robot]
        urdf = "arm.urdf"
        [[controller.laws]]
        type = "hold"
    """)
    (tmp_path / "m.toml").write_text(toml)
    assert main(["run", str(tmp_path / "m.toml"), "--quiet", "--no-replay", "--no-figures",
                 "--out", str(tmp_path / "a")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "mimics joint 'j1'" in err
    (tmp_path / "m.toml").write_text(toml.replace('urdf = "arm.urdf"',
                                                  'urdf = "arm.urdf"\nmimic = "independent"'))
    assert main(["run", str(tmp_path / "m.toml"), "--quiet", "--no-replay", "--no-figures",
                 "--out", str(tmp_path / "b")]) == 0


@pytest.mark.parametrize("xml", [
    robot(link("base", None), link("l1"), joint("j1", "base", "l1"), joint("j2", "l1", "no")),
    robot(*TWO, joint("j1", "base", "l1")),
])
def test_the_command_line_prints_one_line_and_no_parser_noise(tmp_path, xml):
    """urdfdom writes its own 'Error: Failed to build tree' lines on stderr (fd 2): they
    must not reach the user, since the check runs before Pinocchio parses."""
    (tmp_path / "bad.urdf").write_text(xml)
    (tmp_path / "s.toml").write_text(
        'name = "s"\nduration = 0.05\ndt = 1e-3\n[robot]\nurdf = "bad.urdf"\n'
        '[[controller.laws]]\ntype = "hold"\n')
    proc = subprocess.run([sys.executable, "-m", "scara_pin.app.cli", "run",
                           str(tmp_path / "s.toml"), "--quiet"], capture_output=True,
                          text=True, cwd=tmp_path, timeout=300)
    assert proc.returncode == 2
    assert proc.stderr.startswith("scara-pin: error: ") and proc.stderr.count("\n") == 1
    assert "Failed to" not in proc.stderr and "urdfdom" not in proc.stderr


def test_errors_are_the_projects():
    for xml in (robot(*TWO, joint("j1", "base", "l1")),
                two_joints(joint("j2", "l1", "l2", axis="0 0 0"))):
        with pytest.raises(ScaraPinError):
            RobotModel.from_urdf(xml)


def test_a_continuous_joint_needs_no_limit():
    xml = two_joints(joint("j2", "l1", "l2", kind="continuous").replace(
        '<limit lower="-1" upper="1" effort="10" velocity="1"/>', ""))
    assert RobotModel.from_urdf(xml).joint_kinds["j2"] == "continuous"


def test_two_joints_about_one_axis_are_named():
    """Each joint moves inertia, but both turn the same body about the same axis."""
    xml = robot(link("base", None), link("l1", None), link("l2"),
                joint("j1", "base", "l1"), joint("j2", "l1", "l2").replace(
                    '<origin xyz="0.2 0 0"/>', '<origin xyz="0 0 0"/>'))
    with pytest.raises(ModelError, match=r"joints 'j1' and 'j2' move the robot the same way"):
        RobotModel.from_urdf(xml)


def test_moved_inertia_margin_bounds_mass_scalings():
    """The margin's promise: scaling link masses by factors whose spread ``max / min``
    (1 included) stays under the margin keeps the check passing; a failing model has
    margin 0.  Checked on a two-link arm whose second link is nearly a point mass on its
    axis (a small margin), against :func:`check_moved_inertia` itself."""
    from scara_pin.model.urdf_checks import check_moved_inertia, moved_inertia_margin

    thin = ('<link name="l2"><inertial><origin xyz="1e-5 0 0"/><mass value="1"/>'
            '<inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/></inertial></link>')
    xml = robot(link("base", None), link("l1"), thin, joint("j1", "base", "l1"),
                joint("j2", "l1", "l2"))
    model = RobotModel.from_urdf(xml)
    margin = moved_inertia_margin(model.pin_model)
    assert 10.0 < margin < 1e4  # M[j2, j2] = 1e-10 against M[j1, j1] of about 0.2
    rng = np.random.default_rng(3)
    kept = 0
    for _ in range(40):
        s1, s2 = (float(x) for x in np.exp(rng.uniform(-4.0, 4.0, 2)))
        spread = max(1.0, s1, s2) / min(1.0, s1, s2)
        if spread < margin:
            kept += 1
            scaled = model.with_overrides({"l1.mass": f"*{s1!r}", "l2.mass": f"*{s2!r}"})
            check_moved_inertia(scaled.pin_model)  # the promise: no ModelError
    assert kept >= 10
    # not a vacuous bound: a scaling well beyond the margin is refused
    with pytest.raises(ModelError, match="joint 'j2'"):
        model.with_overrides({"l2.mass": f"*{1.0 / (100.0 * margin)!r}"})
    on_axis = thin.replace('xyz="1e-5 0 0"', 'xyz="0 0 0"')
    failing = robot(link("base", None), link("l1"), on_axis, joint("j1", "base", "l1"),
                    joint("j2", "l1", "l2"))
    with pytest.raises(ModelError):
        RobotModel.from_urdf(failing)
    import pinocchio as pin
    pm = pin.buildModelFromXML(failing)
    assert moved_inertia_margin(pm) == 0.0

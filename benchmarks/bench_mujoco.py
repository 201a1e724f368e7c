"""The reference of issue 14's speed target: one ``mujoco.mj_step`` of the paper's SCARA.

Run ``python benchmarks/bench_mujoco.py`` (``--help`` for options; needs the optional
``bench`` extra, ``pip install scara-pin[bench]``, i.e. ``mujoco``).

The MuJoCo model is written by :func:`scara_mjcf` from the Pinocchio model of
``urdf/scara.urdf`` (joint placements, axes, masses, centres of mass and inertias read
from ``RobotModel.scara().pin_model``), so that it is the same SCARA: its mass matrix and
bias forces equal Pinocchio's to rounding (``tests/test_mujoco_scara.py``).  It has the
paper's Coulomb friction as joint ``frictionloss`` (q1 0.2 N m, q2 0.1 N m, q3 0.1 N m,
d1 0.1 N), gravity 9.80665 m/s^2 along -z, a 1 ms step, MuJoCo's default (semi-implicit)
Euler integrator and its default constraint solver, no actuators, no controller, and no
contacts (no geom by default; with ``geoms=True`` the URDF's visuals, which never
collide: ``contype = conaffinity = 0``), so that a step is the dynamics and the friction
constraints only.

What is measured, each the best and the median of ``--repeats`` repetitions of
``--steps`` steps from q = [pi/4, pi/4, pi/4, 0], v = 0 (state reset before each
repetition; one warm-up repetition first; the garbage collector off while timing):

python loop
    ``mujoco.mj_step(model, data)`` called once per step from a Python ``for`` loop: what
    a Python user of MuJoCo pays per step.  Its best figure on the model without geoms
    (``reference_us``) is the one issue 14's target compares a compiled closed-loop step
    of the paper scenario with (ratio <= 1);
nstep
    ``mujoco.mj_step(model, data, nstep=steps)``: the same steps looped inside MuJoCo, no
    Python between them, MuJoCo's own floor on this machine (``reference_nstep_us``);
with visual geoms
    both again for the model with the URDF's visuals as non-colliding geoms, to show what
    they cost (the poses of their frames; no collision work), i.e. that the reference is
    the cheaper, stricter one.

With no controller the three revolute joints, whose axes are vertical, stay at rest
(nothing loads them), while the tool shaft ``d1`` slides down under gravity (2.45 N
against 0.1 N of friction, no spring: it falls freely for the whole run).  The four
friction rows are in MuJoCo's constraint solver on every step either way.

The figures go to ``runs/benchmarks/mujoco.json``.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np

if __package__ in (None, ""):  # run as a script: make ``benchmarks`` importable
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks._common import (
    fmt,
    machine_info,
    machine_lines,
    no_gc,
    stats,
    status,
    table,
    write_json,
)

#: The paper's Coulomb friction levels alpha [N m, N m, N m, N] (Section IV).
PAPER_FRICTION = {"q1": 0.2, "q2": 0.1, "q3": 0.1, "d1": 0.1}
#: The paper's initial configuration (q1, q2, q3 = pi/4, d1 = 0).
Q0 = (math.pi / 4, math.pi / 4, math.pi / 4, 0.0)
TIMESTEP = 1e-3  # s

_AXES = {"RX": (1.0, 0.0, 0.0), "RY": (0.0, 1.0, 0.0), "RZ": (0.0, 0.0, 1.0),
         "PX": (1.0, 0.0, 0.0), "PY": (0.0, 1.0, 0.0), "PZ": (0.0, 0.0, 1.0)}


def _num(x: float) -> str:
    """A float written so that MuJoCo's parser reads back the same double."""
    return repr(float(x))


def _vec(v: Any) -> str:
    return " ".join(_num(x) for x in np.asarray(v, dtype=float).ravel())


def _joint_kind_axis(jmodel: Any) -> tuple[str, np.ndarray]:
    """MuJoCo's joint type and the unit axis (in the joint frame) of a Pinocchio joint."""
    name = jmodel.shortname()
    key = name.replace("JointModel", "")
    if key in _AXES:
        kind = "hinge" if key.startswith("R") else "slide"
        return kind, np.array(_AXES[key])
    if key in ("RevoluteUnaligned", "PrismaticUnaligned"):
        axis = np.asarray(jmodel.extract().axis, dtype=float).ravel()
        axis = axis / np.linalg.norm(axis)
        return ("hinge" if key.startswith("Revolute") else "slide"), axis
    raise ValueError(f"joint kind {name} has no one-dof MuJoCo equivalent here "
                     "(revolute and prismatic joints only; a continuous joint has nq = 2)")


def _quat_wxyz(rot: np.ndarray) -> np.ndarray:
    """MuJoCo's quaternion (w, x, y, z) of a rotation matrix."""
    import pinocchio as pin

    c = pin.Quaternion(np.asarray(rot, dtype=float)).coeffs()  # x, y, z, w
    return np.array([c[3], c[0], c[1], c[2]])


def _urdf_visuals(urdf_path: Path) -> tuple[dict[str, str], dict[str, list[ET.Element]]]:
    """``joint name -> child link`` and ``link -> its <visual> elements`` of a URDF."""
    root = ET.parse(urdf_path).getroot()
    child_of = {j.get("name"): j.find("child").get("link") for j in root.findall("joint")}
    visuals = {ln.get("name"): ln.findall("visual") for ln in root.findall("link")}
    return child_of, visuals


def _floats(text: str) -> np.ndarray:
    return np.array([float(x) for x in text.split()])


def _visual_geoms(visuals: list[ET.Element], frame: Any, indent: str) -> list[str]:
    """MJCF geoms (not colliding) for URDF visuals, given the link's pose in the body."""
    import pinocchio as pin

    out = []
    for vis in visuals:
        org = vis.find("origin")
        xyz = _floats(org.get("xyz", "0 0 0")) if org is not None else np.zeros(3)
        rpy = _floats(org.get("rpy", "0 0 0")) if org is not None else np.zeros(3)
        pose = frame * pin.SE3(pin.rpy.rpyToMatrix(*rpy), xyz)
        geo = vis.find("geometry")
        if geo is None or len(geo) == 0:
            continue
        g = geo[0]
        if g.tag == "box":
            kind, size = "box", 0.5 * _floats(g.get("size"))
        elif g.tag == "cylinder":
            kind = "cylinder"
            size = np.array([float(g.get("radius")), 0.5 * float(g.get("length"))])
        elif g.tag == "sphere":
            kind, size = "sphere", np.array([float(g.get("radius"))])
        else:  # meshes are not needed for timing
            continue
        out.append(f'{indent}<geom type="{kind}" size="{_vec(size)}" '
                   f'pos="{_vec(pose.translation)}" quat="{_vec(_quat_wxyz(pose.rotation))}" '
                   f'contype="0" conaffinity="0" group="1" mass="0"/>')
    return out


def scara_mjcf(friction: dict[str, float] | None = None, *, geoms: bool = False,
               timestep: float = TIMESTEP) -> str:
    """An MJCF model of the paper's SCARA, built from the numbers of ``urdf/scara.urdf``.

    Everything physical is read from Pinocchio's model of the URDF
    (``scara_pin.RobotModel.scara().pin_model``): each joint's placement in its parent
    (``jointPlacements``), its kind and axis (q1, q2, q3 revolute about +z, d1 prismatic
    along -z), and the inertia of the body behind it (``inertias``: mass, centre of mass,
    rotational inertia about the centre of mass), written as a MuJoCo ``<inertial>`` with
    ``fullinertia``; gravity is Pinocchio's (-9.80665 along z).  MuJoCo's ``qpos``/``qvel``
    are in the same order as Pinocchio's ``q``/``v`` (q1, q2, q3, d1).

    MuJoCo refuses a moving body without mass; the URDF's massless ``link3_rot`` (behind
    q3, see the URDF's header) is therefore merged with its only child ``link3``: one
    MuJoCo body carrying both joints, q3 then d1, with q3's axis and anchor expressed in
    that body's frame.  This is exact: MuJoCo composes the joints of one body in order,
    each in the frame moved by the previous ones, which is Pinocchio's chain
    ``X_q3 R(q3) X_d1 T(d1)``.

    Friction.  ``frictionloss`` is MuJoCo's dry joint friction, and it is not the same
    law as ours.  MuJoCo makes each one a *soft* constraint row of its constraint solver
    (Newton by default): the friction force is bounded by ``frictionloss`` and is found,
    within the solver's tolerance and iteration limit, as the minimiser of a regularised
    problem (``solreffriction``/``solimpfriction``; defaults here), so a joint loaded
    below its friction level does not stick but creeps, slowly.  scara-pin's plant
    solves the set-valued Coulomb law exactly on each step (a joint sticks when the
    friction can hold it, slides against ``alpha sign(v)`` otherwise, no
    regularisation).  The same *parameters*, then, not the same trajectories.

    Not in the model: the paper's unilateral spring on d1 (k = 500 N/m at d0 = 0.5 m,
    an environment, not the robot) and the disturbances; no joint range (the URDF's
    limits are not enforced by scara-pin's plant either; a MuJoCo range would add limit
    constraints); no armature or damping (zero in the URDF); no actuators (zero
    ``qfrc_applied``: no controller).

    Parameters
    ----------
    friction : dict, optional
        ``frictionloss`` per joint name (default :data:`PAPER_FRICTION`; missing joints 0).
    geoms : bool
        Add the URDF's primitive visuals as geoms that never collide (``contype`` and
        ``conaffinity`` 0, no mass: the inertias are the explicit ``<inertial>`` ones).
        Default ``False``: bodies, joints and inertias only.
    timestep : float
        ``<option timestep>`` [s] (default 1e-3).

    Returns
    -------
    str
        The MJCF document (``mujoco.MjModel.from_xml_string`` reads it).
    """
    import pinocchio as pin

    from scara_pin import RobotModel
    from scara_pin.model.robots import scara_urdf_path

    friction = dict(PAPER_FRICTION if friction is None else friction)
    robot = RobotModel.scara()
    model = robot.pin_model
    unknown = set(friction) - set(model.names[1:])
    if unknown:
        raise ValueError(f"friction given for unknown joints {sorted(unknown)}")
    child_of, visuals = _urdf_visuals(scara_urdf_path())
    children: dict[int, list[int]] = {i: [] for i in range(model.njoints)}
    for i in range(1, model.njoints):
        children[model.parents[i]].append(i)

    lines: list[str] = []

    def joint_line(i: int, frame: Any, indent: str) -> str:
        """Joint ``i`` whose own frame is ``frame`` in the MuJoCo body."""
        kind, axis = _joint_kind_axis(model.joints[i])
        name = model.names[i]
        return (f'{indent}<joint name="{name}" type="{kind}" pos="{_vec(frame.translation)}" '
                f'axis="{_vec(frame.rotation @ axis)}" '
                f'frictionloss="{_num(friction.get(name, 0.0))}"/>')

    def emit(i: int, frame_in_parent: Any, pending: list[tuple[int, Any]], depth: int) -> None:
        """Body of joint ``i``; ``pending``: massless joints to carry, their frames in
        the MuJoCo parent; ``frame_in_parent``: joint ``i``'s frame in the MuJoCo parent."""
        inertia = model.inertias[i]
        kids = children[i]
        if inertia.mass <= 0.0:
            if len(kids) != 1 or float(np.abs(inertia.inertia).max()) > 0.0:
                raise ValueError(f"body behind joint {model.names[i]!r} is massless and has "
                                 f"{len(kids)} children: MuJoCo cannot carry it")
            k = kids[0]
            emit(k, frame_in_parent * model.jointPlacements[k],
                 [*pending, (i, frame_in_parent)], depth)
            return
        ind = "  " * depth
        body = child_of.get(model.names[i], model.names[i])
        lines.append(f'{ind}<body name="{body}" pos="{_vec(frame_in_parent.translation)}" '
                     f'quat="{_vec(_quat_wxyz(frame_in_parent.rotation))}">')
        inv = frame_in_parent.inverse()
        for j, fr in pending:
            lines.append(joint_line(j, inv * fr, ind + "  "))
        lines.append(joint_line(i, pin.SE3.Identity(), ind + "  "))
        ii = np.asarray(inertia.inertia)
        full = [ii[0, 0], ii[1, 1], ii[2, 2], ii[0, 1], ii[0, 2], ii[1, 2]]
        lines.append(f'{ind}  <inertial pos="{_vec(inertia.lever)}" '
                     f'mass="{_num(inertia.mass)}" fullinertia="{_vec(full)}"/>')
        if geoms:
            for j, fr in pending:
                lines.extend(_visual_geoms(visuals.get(child_of.get(model.names[j], ""), []),
                                           inv * fr, ind + "  "))
            lines.extend(_visual_geoms(visuals.get(body, []), pin.SE3.Identity(), ind + "  "))
        for k in kids:
            emit(k, model.jointPlacements[k], [], depth + 1)
        lines.append(f"{ind}</body>")

    if geoms:
        root_link = next(iter(set(visuals) - set(child_of.values())), None)
        if root_link is not None:
            lines += _visual_geoms(visuals[root_link], pin.SE3.Identity(), "    ")
    for k in children[0]:
        emit(k, model.jointPlacements[k], [], 2)

    g = np.asarray(model.gravity.linear, dtype=float)
    header = [
        f'<mujoco model="{robot.name}">',
        "  <!-- written by benchmarks/bench_mujoco.py:scara_mjcf from urdf/scara.urdf -->",
        '  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>',
        f'  <option timestep="{_num(timestep)}" gravity="{_vec(g)}" integrator="Euler"/>',
        "  <worldbody>",
    ]
    return "\n".join(header + lines + ["  </worldbody>", "</mujoco>", ""])


def _mujoco() -> Any:
    """The ``mujoco`` module, or ``None`` (it is the optional ``bench`` extra)."""
    try:
        import mujoco
    except ImportError:
        return None
    return mujoco


def _reset(mujoco: Any, model: Any, data: Any) -> None:
    mujoco.mj_resetData(model, data)
    data.qpos[:] = Q0
    data.qvel[:] = 0.0


def mj_step_time(repeats: int = 5, steps: int = 20000, *,
                 geoms: bool = False) -> dict[str, Any]:
    """Time ``mujoco.mj_step`` on :func:`scara_mjcf`'s model.

    Parameters
    ----------
    repeats : int
        Timed repetitions (after one warm-up repetition of each kind).
    steps : int
        Steps per repetition; the state is reset to q = :data:`Q0`, v = 0 before each.
    geoms : bool
        Passed to :func:`scara_mjcf`.

    Returns
    -------
    dict
        ``python_loop_us`` and ``nstep_us``: best, median and samples [µs per step];
        ``nstep_available``; the final state of the last repetition (``qpos_end``), and
        the mean number of constraint rows and solver iterations per step.
    """
    mujoco = _mujoco()
    if mujoco is None:
        raise ImportError("mujoco is not installed (pip install scara-pin[bench])")
    model = mujoco.MjModel.from_xml_string(scara_mjcf(geoms=geoms))
    data = mujoco.MjData(model)
    step = mujoco.mj_step

    def python_loop() -> None:
        for _ in range(steps):
            step(model, data)

    def one(fn: Any) -> float:
        _reset(mujoco, model, data)
        with no_gc():
            t0 = time.perf_counter()
            fn()
            return time.perf_counter() - t0

    one(python_loop)  # warm-up
    loop_t = [one(python_loop) for _ in range(repeats)]
    efc, iters = int(data.nefc), int(data.solver_niter[0])
    qpos_end = data.qpos.copy()

    try:
        one(lambda: step(model, data, nstep=steps))  # warm-up
        nstep_available = True
    except TypeError:  # an older mujoco without nstep
        nstep_available = False
    nstep_t = [one(lambda: step(model, data, nstep=steps)) for _ in range(repeats)] \
        if nstep_available else []
    if nstep_available and not np.allclose(data.qpos, qpos_end, rtol=0, atol=1e-9):
        status("mujoco: nstep and the Python loop ended in different states")
    scale = 1e6 / steps
    return {
        "geoms": geoms, "ngeom": int(model.ngeom), "nbody": int(model.nbody),
        "nv": int(model.nv), "steps": steps, "repeats": repeats,
        "python_loop_us": stats(loop_t, scale),
        "nstep_available": nstep_available,
        "nstep_us": stats(nstep_t, scale) if nstep_t else None,
        "nefc_last_step": efc, "solver_iterations_last_step": iters,
        "solver": int(model.opt.solver), "integrator": int(model.opt.integrator),
        "qpos_end": qpos_end,
    }


def run(repeats: int = 5, steps: int = 20000) -> dict[str, Any]:
    """Time ``mj_step`` without and with the visual geoms; ``available`` False without mujoco.

    Parameters
    ----------
    repeats, steps : int
        See :func:`mj_step_time`.

    Returns
    -------
    dict
        ``available``, ``mujoco`` (version), ``machine``, ``bare`` and ``with_geoms``
        (:func:`mj_step_time`); ``reference_us``: the figure issue 14's target uses, the
        best Python-loop time of the model without geoms (:func:`scara_mjcf`'s default);
        ``reference_nstep_us``: the same model's best ``nstep`` time (no Python per step).
    """
    out: dict[str, Any] = {"machine": machine_info()}
    mujoco = _mujoco()
    if mujoco is None:
        out.update(available=False,
                   reason="mujoco is not installed (optional: pip install scara-pin[bench])")
        return out
    out.update(available=True, mujoco=mujoco.__version__, timestep=TIMESTEP,
               friction=PAPER_FRICTION, q0=list(Q0))
    status("mujoco: mj_step, model without geoms")
    out["bare"] = mj_step_time(repeats, steps, geoms=False)
    status("mujoco: mj_step, model with visual geoms")
    out["with_geoms"] = mj_step_time(repeats, steps, geoms=True)
    out["reference_us"] = out["bare"]["python_loop_us"]["best"]
    nstep = out["bare"]["nstep_us"]
    out["reference_nstep_us"] = nstep["best"] if nstep else None
    return out


def summary_lines(res: dict[str, Any]) -> list[str]:
    """The table of :func:`run`'s figures (or one line saying mujoco is missing).

    Parameters
    ----------
    res : dict

    Returns
    -------
    list of str
    """
    if not res.get("available"):
        return [f"mujoco mj_step: not measured ({res.get('reason', 'mujoco not available')})"]
    rows = []
    for key, label in (("bare", "SCARA, no geom"), ("with_geoms", "SCARA, visual geoms")):
        r = res[key]
        for kind, fig in (("python loop", r["python_loop_us"]), ("nstep", r["nstep_us"])):
            if fig is None:
                rows.append([label, kind, "-", "-"])
            else:
                rows.append([label, kind, fmt(fig["best"]), fmt(fig["median"])])
    r = res["bare"]
    return table(["model", "mj_step called by", "best [µs]", "median [µs]"], rows,
                 title=f"mujoco {res['mujoco']} mj_step, 1 ms, frictionloss on, no "
                       f"controller, {r['repeats']} x {r['steps']} steps (issue 14's "
                       f"reference: {fmt(res['reference_us'])} µs)")


def main() -> None:
    """Command line: run, print, write ``runs/benchmarks/mujoco.json``."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--steps", type=int, default=20000)
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--print-mjcf", action="store_true", help="print the model and exit")
    parser.add_argument("--geoms", action="store_true",
                        help="with --print-mjcf: include the visual geoms")
    args = parser.parse_args()
    if args.print_mjcf:
        print(scara_mjcf(geoms=args.geoms), end="")
        return
    res = run(args.repeats, args.steps)
    print("\n".join(machine_lines(res["machine"])))
    print("\n".join(summary_lines(res)))
    print(f"wrote {write_json('mujoco.json', res, args.out)}")


if __name__ == "__main__":
    main()

"""Summary metrics of a run (the keys of ``summary.json``) and its verdict.

The verdict (``summary["objectives"]``, :func:`judge_objectives`) is computed here, once,
from the scenario's tolerances (``[objectives]``); a sweep's report only reads it.
"""

from __future__ import annotations

import functools
import math
import platform
from typing import Any

import numpy as np

from scara_pin.model.dynamics import mass_matrices
from scara_pin.results import SimResult

from .schema import ObjectivesSpec

__all__ = [
    "CRITERIA",
    "judge_objectives",
    "objectives_not_run",
    "path_errors",
    "sampling_band",
    "summarize",
    "verdict_line",
    "versions",
]

#: The criteria of a verdict, in the order they are reported: the run reached its final
#: time; the steady tracking error, the steady force error and the contact of every force
#: law are within the scenario's ``[objectives]``.
CRITERIA = ("ran to the end", "tracking", "force", "contact")


def versions() -> dict[str, str]:
    """Versions of Python and of the libraries a result depends on.

    Returns
    -------
    dict of str to str
        A new dict (read once per process: the installed versions do not change).
    """
    return dict(_versions())


@functools.cache
def _versions() -> dict[str, str]:
    import importlib.metadata as md

    out = {"python": platform.python_version()}
    for dist in ("scara-pin", "pin", "numpy", "scipy", "numba", "meshcat", "yourdfpy",
                 "example-robot-data"):
        try:
            out[dist] = md.version(dist)
        except md.PackageNotFoundError:
            out[dist] = "not installed"
    return out


def _first(mask: np.ndarray, t: np.ndarray) -> float | None:
    idx = np.flatnonzero(mask)
    return float(t[idx[0]]) if idx.size else None


def _steady(t: np.ndarray) -> slice:
    """The steady window of a run, ``t >= t0 + duration / 2``, as the slice of its rows.

    A result's times never decrease, so the window is the rows from the first one in it
    on: a slice (a view), the same rows as the mask ``t >= t0 + duration / 2`` without
    copying them.
    """
    return slice(int(np.searchsorted(t, t[0] + float(t[-1] - t[0]) / 2, side="left")), None)


def _nonempty(window: slice, n: int) -> bool:
    return window.start < n


def _tracking_errors(result: SimResult, laws) -> tuple[list[int], np.ndarray | None]:
    """The tracked joints' indices and ``q - q_d`` on them (None without a trajectory)."""
    index = {name: i for i, name in enumerate(result.joint_names)}
    tracked = sorted(index[n] for law in laws for n in law.tracked_joints)
    q_des = result.logs.get("q_des")
    if q_des is None or not tracked:
        return tracked, None
    # joint positions, not configuration entries: a continuous joint's (cos, sin) is an angle
    pos = result.joint_positions()
    cols: slice | list[int] = tracked
    if tracked == list(range(tracked[0], tracked[-1] + 1)):  # joints in a row: views, not
        cols = slice(tracked[0], tracked[-1] + 1)  # copies of q and of the strided log
    # column-major, as q[:, tracked] - q_des[:, tracked] gives it: the reductions over its
    # rows (the RMSE's mean) then sum in the same order, to the bit
    e = np.empty((len(pos), len(tracked)), order="F")
    np.subtract(pos[:, cols], q_des[:, cols], out=e)
    return tracked, e


def _contact_name(c: Any) -> str:
    return str(c.get("joint") or c.get("frame"))


def _force_laws(result: SimResult, laws) -> list[tuple[str, np.ndarray, float]]:
    """``(contact, f, f_d)`` of each force law: the force of the plant's contact it
    regulates (zero throughout when the plant has none there) and its desired force."""
    names = [_contact_name(c) for c in result.metadata.contacts]
    out = []
    for law in laws:
        if law.force_objective is not None:
            name, fd = law.force_objective
            f = (result.contact_force[:, names.index(name)] if name in names
                 else np.zeros(len(result)))
            out.append((name, f, float(fd)))
    return out


def path_errors(result: SimResult, laws) -> list[tuple[str, np.ndarray]]:
    """``(frame, e)`` of each law that tracks a path in a plane: ``e`` the in-plane
    distance ``|(I - n n^T)(x - x_des)|`` [m] per row (logs ``x`` and ``x_des``).

    Parameters
    ----------
    result : SimResult
    laws : list of JointLaw

    Returns
    -------
    list of (str, numpy.ndarray)
    """
    x, xd = result.logs.get("x"), result.logs.get("x_des")
    out = []
    for law in laws:
        plane = law.path_plane
        if plane is None or x is None or xd is None:
            continue
        d = x - xd
        d = d - np.outer(d @ plane.normal, plane.normal)
        out.append((str(law.frame), np.linalg.norm(d, axis=1)))
    return out


def _number(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def objectives_not_run() -> dict[str, Any]:
    """The verdict of a run that produced no result (it failed before its final time).

    Same keys as :func:`judge_objectives`; the measured values are None.

    Returns
    -------
    dict
    """
    return {"holds": False, "failed": ["ran to the end"],
            "tracking": {"tolerance": None, "worst": None, "joint": None, "holds": False},
            "force": {"tolerance": None, "worst": None, "joint": None, "holds": False},
            "contact": {"holds": False, "lost": []}}


def judge_objectives(result: SimResult, laws, objectives: ObjectivesSpec) -> dict[str, Any]:
    """Did the run hold its objectives?  The verdict ``summary["objectives"]``.

    Measured over the steady window ``t >= t0 + duration / 2``:

    * ``tracking``: the largest ``|q - q_d|`` over every tracked joint, and the largest
      in-plane path error of every law that tracks a path (:func:`path_errors`), is at
      most ``objectives.tracking`` (holds when nothing is tracked);
    * ``force``: the largest ``|f - f_d|`` of every force law is at most
      ``objectives.force`` (holds when there is no force law);
    * ``contact``: no force law loses its contact, i.e. its force is never 0 in the
      window and the run's final force is not 0 (a force law on a joint without a
      spring has lost it throughout);
    * ``ran to the end``: the run reached its final time.

    Parameters
    ----------
    result : SimResult
        The run.
    laws : list of JointLaw
        The control laws (their ``tracked_joints``; the force laws' joint and ``f_desired``).
    objectives : ObjectivesSpec
        The tolerances (the scenario's ``[objectives]``).

    Returns
    -------
    dict
        ``{"holds", "failed", "tracking", "force", "contact"}``: ``failed`` lists the
        criteria that fail, in the order of :data:`CRITERIA`; ``tracking`` and ``force``
        are ``{"tolerance", "worst", "joint", "holds"}`` (``worst`` None when nothing is
        measured, ``joint`` where the worst error is); ``contact`` is ``{"holds", "lost"}``
        with the joints of the force laws that lost it.
    """
    return _judge(result, laws, objectives, *_tracking_errors(result, laws))


def _judge(result: SimResult, laws, objectives: ObjectivesSpec, tracked: list[int],
           e: np.ndarray | None) -> dict[str, Any]:
    """:func:`judge_objectives` with the tracking errors ``e`` on joints ``tracked``."""
    steady = _steady(result.t)
    some = _nonempty(steady, len(result))
    names = list(result.joint_names)
    tracking: dict[str, Any] = {"tolerance": float(objectives.tracking), "worst": None,
                                "joint": None, "holds": True}
    if e is not None and some:
        worst = np.max(np.abs(e[steady]), axis=0)
        j = int(np.argmax(np.where(np.isfinite(worst), worst, np.inf)))
        tracking.update(worst=_number(worst[j]), joint=names[tracked[j]],
                        holds=bool(worst[j] <= objectives.tracking))
    for frame, err in path_errors(result, laws):
        if not some:
            continue
        w = float(np.max(err[steady]))
        if tracking["worst"] is None or not w <= tracking["worst"]:
            tracking.update(worst=_number(w), joint=f"path of {frame}")
        if not w <= objectives.tracking:
            tracking["holds"] = False
    force: dict[str, Any] = {"tolerance": float(objectives.force), "worst": None,
                             "joint": None, "holds": True}
    lost = []
    for joint, f, fd in _force_laws(result, laws):
        err = float(np.max(np.abs(f[steady] - fd)))
        if force["worst"] is None or not err <= force["worst"]:
            force.update(worst=_number(err), joint=joint)
        if not err <= objectives.force:
            force["holds"] = False
        if np.any(f[steady] <= 0.0) or f[-1] <= 0.0:
            lost.append(joint)
    contact = {"holds": not lost, "lost": lost}
    held = {"ran to the end": bool(result.success), "tracking": tracking["holds"],
            "force": force["holds"], "contact": contact["holds"]}
    failed = [c for c in CRITERIA if not held[c]]
    return {"holds": not failed, "failed": failed, "tracking": tracking, "force": force,
            "contact": contact}


def _measured(part: dict[str, Any], unit: str, none: str) -> str:
    worst, tol, where = part.get("worst"), part.get("tolerance"), part.get("joint")
    if worst is None:
        return none
    sign = "<=" if part.get("holds") else ">"
    at = f" ({where})" if where else ""
    return f"{worst:.3g}{unit}{at} {sign} tolerance {tol:g}{unit}"


def verdict_line(objectives: dict[str, Any] | None) -> str:
    """One line saying whether a run held its objectives, and which criterion failed.

    Parameters
    ----------
    objectives : dict or None
        A summary's ``objectives`` (:func:`judge_objectives`).

    Returns
    -------
    str
        E.g. ``objectives held: tracking 0.0034 (q3) <= tolerance 0.01; force 0.0066 N
        (d1) <= tolerance 0.1 N; contact kept``, or ``objectives NOT held (failed: force,
        contact): ...``.
    """
    if not objectives:
        return "objectives: not judged"
    tracking = objectives.get("tracking", {})
    force = objectives.get("force", {})
    contact = objectives.get("contact", {})
    parts = [f"tracking {_measured(tracking, '', 'not measured (nothing tracked)')}",
             f"force {_measured(force, ' N', 'not measured (no force law)')}"]
    lost = contact.get("lost") or []
    if force.get("worst") is not None or lost:
        parts.append("contact kept" if not lost else "contact lost (" + ", ".join(lost) + ")")
    if "ran to the end" in objectives.get("failed", []):
        parts.insert(0, "the run did not reach its final time")
    failed = objectives.get("failed", [])
    head = ("objectives held" if objectives.get("holds")
            else f"objectives NOT held (failed: {', '.join(failed)})")
    return f"{head}: " + "; ".join(parts)


def sampling_band(result: SimResult, model, laws, bounds_a, bounds_b, period: float):
    """Width of the band one control sample can move each sliding variable by.

    ``T sum_j |M^-1_ij| (beta_j + A_j + B_j)``, maximised along the run: a law in
    sliding mode keeps ``|s_i|`` within it whatever the discretisation.

    Parameters
    ----------
    result : SimResult
        The run (its configurations).
    model : RobotModel
        The model M(q) is evaluated with.
    laws : list of JointLaw
        The control laws (their declared ``switching_gains``).
    bounds_a, bounds_b : numpy.ndarray
        Disturbance and friction bounds per joint.
    period : float
        Control period T.

    Returns
    -------
    numpy.ndarray, shape (nv,)
        NaN for joints without a sliding variable.
    """
    nv = model.nv
    beta = np.zeros(nv)
    has = np.zeros(nv, dtype=bool)
    for law in laws:  # each law declares its switching gains
        for name, gain in law.switching_gains.items():
            i = model.joint_index(name)
            beta[i] = gain
            has[i] = True
    drive = beta + bounds_a + bounds_b
    worst = np.zeros(nv)
    step = max(1, len(result) // 200)
    rows = result.q[::step]
    if len(rows):
        # one call inverts them all (LAPACK's solve of each matrix, as one call each would)
        inverses = np.linalg.inv(mass_matrices(model.pin_model, model.create_data(),
                                                np.ascontiguousarray(rows)))
        worst = np.max(np.abs(inverses) @ drive, axis=0)
    band = period * worst
    band[~has] = np.nan
    return band


def summarize(
    result: SimResult,
    *,
    scenario: str,
    discretization: str,
    control_period: float,
    seed: int,
    wall_time_s: float,
    laws: list[Any],
    model,
    bounds_a: np.ndarray,
    bounds_b: np.ndarray,
    sliding_conditions: dict[str, Any],
    objectives: ObjectivesSpec | None = None,
) -> dict[str, Any]:
    """The summary of a run, as written to ``summary.json``.

    Arrays follow the joint order (``joint_names``); tracking metrics cover the joints
    with a desired trajectory from a tracking law (``tracked_joints``).  On a robot
    without contact the contact metrics (``first_contact_time``, ``peak_contact_force``,
    ``final_force``, ``force_settling_time``, ``contact_losses``,
    ``steady_max_force_error``) are None: not measured, rather than 0.  ``objectives`` is
    the verdict (:func:`judge_objectives`).

    Parameters
    ----------
    result : SimResult
    scenario : str
        Scenario name.
    discretization : str
    control_period : float
    seed : int
    wall_time_s : float
        Wall time of the simulation.
    laws : list of JointLaw
        The control laws (their declared ``tracked_joints`` and ``switching_gains``).
    model : RobotModel
        The controller's model.
    bounds_a, bounds_b : numpy.ndarray
        Disturbance and friction bounds.
    sliding_conditions : dict
        :meth:`SlidingReport.to_dict` of the gains.
    objectives : ObjectivesSpec, optional
        The tolerances of the verdict (default: the schema's, ``ObjectivesSpec()``).

    Returns
    -------
    dict
    """
    t = result.t
    duration = float(t[-1] - t[0])
    names = list(result.joint_names)
    tracked, e = _tracking_errors(result, laws)
    out: dict[str, Any] = {
        "scenario": scenario,
        "discretization": discretization,
        "dt": float(result.metadata.dt if result.metadata.dt is not None else t[1] - t[0]),
        "control_period": float(control_period),
        "duration": duration,
        "steps": len(result) - 1,
        "wall_time_s": float(wall_time_s),
        "joint_names": names,
        "tracked_joints": [names[i] for i in tracked],
        "success": bool(result.success),
        "message": result.message,
    }
    if e is not None:
        half = _steady(t)
        out["tracking_rmse"] = np.sqrt(np.mean(e**2, axis=0)).tolist()
        out["steady_max_abs_error"] = np.max(np.abs(e[half]), axis=0).tolist()
    else:
        out["tracking_rmse"] = []
        out["steady_max_abs_error"] = []
    s = result.logs.get("s")
    reach = None
    if s is not None:
        band = sampling_band(result, model, laws, bounds_a, bounds_b, control_period)
        cols = np.flatnonzero(np.isfinite(band))
        outside = np.any(np.abs(s[:, cols]) > band[cols], axis=1)
        idx = np.flatnonzero(outside)
        reach = None if cols.size == 0 else 0.0 if idx.size == 0 else (  # no band: none
            float(t[idx[-1] + 1]) if idx[-1] + 1 < len(t) else None)
        out["sampling_band"] = [None if not math.isfinite(b) else float(b) for b in band]
    out["reaching_time"] = reach
    paths = path_errors(result, laws)
    if paths:
        half = _steady(t)
        out["path_rmse"] = [float(np.sqrt(np.mean(err**2))) for _, err in paths]
        out["steady_path_error"] = [float(np.max(err[half])) for _, err in paths]
    else:
        out["path_rmse"] = out["steady_path_error"] = None
    out["reaching_time_bound"] = sliding_conditions.get("reaching_time_bound")
    fc = result.contact_force
    if fc.shape[1]:
        f = fc[:, 0]
        f_des = result.logs.get("f_des")
        fd = float(f_des[-1, 0]) if f_des is not None and np.isfinite(f_des[-1, 0]) else None
        in_contact = f > 0.0
        first = _first(in_contact, t)
        out["first_contact_time"] = first
        out["peak_contact_force"] = float(np.max(f))
        out["final_force"] = float(f[-1])
        if fd is not None:
            off = np.abs(f - fd) > 0.02 * fd
            idx = np.flatnonzero(off)
            out["force_settling_time"] = float(t[idx[-1]]) if idx.size else float(t[0])
            out["steady_max_force_error"] = float(np.max(np.abs(f[_steady(t)] - fd)))
        else:
            out["force_settling_time"] = None
        if first is not None:
            k0 = int(np.argmax(in_contact))
            c = in_contact[k0:]
            out["contact_losses"] = int(np.sum(c[:-1] & ~c[1:]))
        else:
            out["contact_losses"] = 0
    else:
        out.update(first_contact_time=None, peak_contact_force=None, final_force=None,
                   force_settling_time=None, steady_max_force_error=None, contact_losses=None)
    dtau = np.abs(np.diff(result.tau, axis=0))
    out["control_total_variation_per_s"] = (np.sum(dtau, axis=0) / duration).tolist()
    half = _steady(t)
    half = slice(max(half.start - 1, 0), None)  # the differences ending in the window
    out["steady_control_total_variation_per_s"] = (
        np.sum(dtau[half], axis=0) / (duration / 2)).tolist()
    out["sliding_conditions"] = sliding_conditions
    out["objectives"] = _judge(
        result, laws, objectives if objectives is not None else ObjectivesSpec(), tracked, e)
    out["versions"] = versions()
    out["seed"] = int(seed)
    return out

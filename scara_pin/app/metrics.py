"""Summary metrics of a run (the keys of ``summary.json``)."""

from __future__ import annotations

import math
import platform
from typing import Any

import numpy as np

from scara_pin.results import SimResult

__all__ = ["sampling_band", "summarize", "versions"]


def versions() -> dict[str, str]:
    """Versions of Python and of the libraries a result depends on.

    Returns
    -------
    dict of str to str
    """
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
    for q in result.q[::step]:
        Minv = np.linalg.inv(model.mass_matrix(q))
        worst = np.maximum(worst, np.abs(Minv) @ drive)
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
) -> dict[str, Any]:
    """The summary of a run, as written to ``summary.json``.

    Arrays follow the joint order (``joint_names``); tracking metrics cover the joints
    with a desired trajectory from a tracking law (``tracked_joints``).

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

    Returns
    -------
    dict
    """
    t = result.t
    duration = float(t[-1] - t[0])
    names = list(result.joint_names)
    index = {name: i for i, name in enumerate(names)}
    tracked = sorted(index[n] for law in laws for n in law.tracked_joints)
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
    q_des = result.logs.get("q_des")
    if q_des is not None and tracked:
        e = result.q[:, tracked] - q_des[:, tracked]
        half = t >= t[0] + duration / 2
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
        reach = 0.0 if idx.size == 0 else (
            float(t[idx[-1] + 1]) if idx[-1] + 1 < len(t) else None)
        out["sampling_band"] = [None if not math.isfinite(b) else float(b) for b in band]
    out["reaching_time"] = reach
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
            out["steady_max_force_error"] = float(np.max(np.abs(f[t >= t[0] + duration / 2] - fd)))
        else:
            out["force_settling_time"] = None
        if first is not None:
            k0 = int(np.argmax(in_contact))
            c = in_contact[k0:]
            out["contact_losses"] = int(np.sum(c[:-1] & ~c[1:]))
        else:
            out["contact_losses"] = 0
    else:
        out.update(first_contact_time=None, peak_contact_force=0.0, final_force=0.0,
                   force_settling_time=None, contact_losses=0)
    dtau = np.abs(np.diff(result.tau, axis=0))
    out["control_total_variation_per_s"] = (np.sum(dtau, axis=0) / duration).tolist()
    half = t[1:] >= t[0] + duration / 2
    out["steady_control_total_variation_per_s"] = (
        np.sum(dtau[half], axis=0) / (duration / 2)).tolist()
    out["sliding_conditions"] = sliding_conditions
    out["versions"] = versions()
    out["seed"] = int(seed)
    return out

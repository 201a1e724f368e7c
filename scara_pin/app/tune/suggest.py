r"""The analytic first guess of a scenario's gains, from its bounds and a settling time.

For every law the project knows the formula of (the others are left as they are):

* **sliding-mode tracker** (eq. 9, ``s = mu e + e_dot``) on joints ``J``, with the
  designer's bounds ``|w_i| <= A_i`` and Coulomb levels ``alpha_i <= B_i`` (the scenario's
  ``[bounds]``, :func:`scara_pin.app.runner.bounds_of`):

  - ``beta`` from the equivalent-control condition
    (:mod:`scara_pin.controllers.conditions`: in sliding ``beta xi_eq = p`` must hold for
    every admissible perturbation) with a margin ``m > 1``: for the unit vector
    ``beta_i = m sqrt(n) (A_i + B_i)``, so that ``||(A + B) / beta||_2 = 1 / m``; for the
    sign law and the boundary layer ``beta_i = m (A_i + B_i)``, so that
    ``max (A_i + B_i) / beta_i = 1 / m``;
  - ``mu`` from the settling time ``T`` of the error on the sliding surface: there
    ``e_dot = -mu e``, ``e = e0 exp(-mu t)`` is within 2 % of zero after
    ``ln(50) / mu ~ 4 / mu`` (the first-order 2 % settling time, Ogata, *Modern Control
    Engineering*, 5th ed., sec. 5-3): ``mu = 4 / T``;
  - ``lam`` (the reaching law's linear rate, ``s_dot = -lam s - ...``) five times
    faster than the error's decay, ``lam = 5 mu = 20 / T``: the reaching phase short
    against the sliding phase, the time-scale separation of Slotine and Li, *Applied
    Nonlinear Control* (1991), sec. 7.1;

* **integral sliding-mode force law** (eqs. 16-18, ``s4 = mu d + d_dot + gamma int(f_c -
  f_d)``): on ``s4 = 0`` in contact (``f_c = k (d - d0)``), ``d_ddot + mu d_dot + gamma k
  (d - d_d) = 0``, a second-order system of natural frequency ``w = sqrt(gamma k)`` and
  damping ``mu / (2 w)``.  Critically damped (damping 1) it settles within 2 % after about
  ``5.83 / w`` (Ogata, sec. 5-3): ``w = 5.83 / T``, ``gamma = w^2 / k``, ``mu = 2 w``;
  ``lam = 20 / T`` as for the tracker; ``beta = m (A + B)`` (the condition ``beta > A +
  B``, Section III-C of the paper).

The perturbation the laws see includes what the controller's model gets wrong (a heavier
tool is ``delta_m g`` more on the force axis): put it into ``[bounds]`` (``--set
bounds.disturbance.d1=...``) for the guess to cover it.  The paper's eigenvalue condition
is not sought (its ``beta`` grows with the condition number of ``M``, four decades for the
SCARA); the report says whether it holds.

* **super-twisting tracker and force law** (``u = -lambda1 |s|^(1/2) sgn(s) + nu``,
  ``nu' = -lambda2 sgn(s)``): from the bound ``L`` on the perturbation's rate in the units
  of ``ds/dt`` (:func:`scara_pin.controllers.super_twisting_bound`, from ``[bounds]``'s
  ``disturbance_rate``), Levant's (1993) choice ``lambda2 = 1.1 L``, ``lambda1 =
  1.5 sqrt(L)`` on ``margin * L``; Coulomb friction is not Lipschitz, so ``lambda2`` is
  also at least what absorbs a velocity reversal's jump ``|W^-1| 2B`` within
  ``0.02 T``, and ``lambda1`` keeps Levant's proportion ``lambda1 = 1.5 sqrt(lambda2 /
  1.1)``; ``mu`` as for the first-order laws.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from scara_pin.controllers import super_twisting_bound
from scara_pin.errors import ScaraPinError, ScenarioError
from scara_pin.io import atomic_write_text

from ..build import build
from ..runner import bounds_of, disturbance_rate_of, sliding_report
from ..scenario import load_scenario
from ..sweep.plan import toml_value
from .outputs import scenario_with

__all__ = ["Suggestion", "suggest_gains", "write_suggestion"]

#: The critically damped second-order system's 2 % settling time, times its frequency.
_CRITICAL_SETTLING = 5.83

#: The time a super-twisting law's integral term takes to absorb a friction reversal, as
#: a fraction of the settling time.
_JUMP_FRACTION = 0.02


def _round(x: float) -> float:
    return float(f"{x:.4g}")


@dataclass
class Suggestion:
    """The suggested gains of a scenario and their sliding conditions.

    Attributes
    ----------
    scenario_path : str
        The scenario file.
    sets : list of str
        The ``--set`` assignments applied first.
    values : dict
        Dotted scenario key to suggested value (``controller.laws.0.beta`` to a list).
    notes : list of str
        One line per law: its formulas' inputs, or why it was left alone.
    report : SlidingReport
        The sliding conditions of the scenario with the suggested gains.
    settling_time : float
        The target used [s].
    margin : float
        The margin used on the perturbation bounds.
    """

    scenario_path: str
    sets: list[str]
    values: dict[str, Any]
    notes: list[str]
    report: Any
    settling_time: float
    margin: float

    def assignments(self) -> list[str]:
        """The suggestion as ``--set`` assignments.

        Returns
        -------
        list of str
        """
        return [f"{k}={toml_value(v)}" for k, v in self.values.items()]

    def text(self) -> str:
        """What ``scara-pin suggest-gains`` prints.

        Returns
        -------
        str
        """
        lines = [f"suggested gains for '{Path(self.scenario_path).name}' (settling time "
                 f"{self.settling_time:g} s, margin {self.margin:g} on the bounds):"]
        lines += [f"  {a}" for a in self.assignments()]
        lines += [f"  {n}" for n in self.notes]
        lines.append("sliding conditions with these gains:")
        lines.append(self.report.table())
        return "\n".join(lines)


def suggest_gains(scenario: str | os.PathLike[str], *, sets: Sequence[str] = (),
                  settling_time: float = 1.0, margin: float = 1.5) -> Suggestion:
    """Suggest gains for a scenario's laws from its bounds and a settling-time target.

    Parameters
    ----------
    scenario : str or path
        Scenario file or packaged name.
    sets : sequence of str, optional
        ``--set`` assignments applied first (the bounds among them).
    settling_time : float, optional
        Target 2 % settling time of the errors on their sliding surfaces [s].
    margin : float, optional
        Factor (> 1) over the perturbation bounds for the switching gains.

    Returns
    -------
    Suggestion

    Raises
    ------
    ScenarioError
        ``settling_time`` not > 0, ``margin`` not > 1, or the scenario refused.
    """
    if not (isinstance(settling_time, int | float) and math.isfinite(settling_time)
            and settling_time > 0):
        raise ScenarioError(f"--settling-time {settling_time!r}: expected a time > 0 [s]")
    if not (isinstance(margin, int | float) and math.isfinite(margin) and margin > 1):
        raise ScenarioError(f"--margin {margin!r}: expected a factor > 1")
    name = os.fspath(scenario) if isinstance(scenario, os.PathLike) else scenario
    spec, path = load_scenario(name, list(sets))
    built = build(spec, path.parent)
    A, B = bounds_of(spec, built.plant)
    need_all = A + B
    T = float(settling_time)
    values: dict[str, Any] = {}
    notes: list[str] = []
    R = None  # the disturbance-rate bound, for the super-twisting laws
    for i, (law_spec, law) in enumerate(zip(spec.controller.laws, built.laws, strict=True)):
        key = f"controller.laws.{i}"
        kind = law_spec.type
        if kind == "sliding_mode":
            idx = np.asarray(law.joint_idx)
            need = np.maximum(need_all[idx], 1e-3)
            scale = margin * math.sqrt(len(idx)) if law_spec.switching == "unit_vector" \
                else margin
            values[f"{key}.beta"] = [_round(scale * x) for x in need]
            values[f"{key}.mu"] = [_round(4.0 / T)] * len(idx)
            values[f"{key}.lam"] = [_round(20.0 / T)] * len(idx)
            notes.append(f"law {i} (sliding_mode on {', '.join(law.joint_names)}): beta = "
                         f"{scale:.4g} (A+B) with A+B = {[_round(x) for x in need]}; "
                         f"mu = 4/T, lam = 20/T")
        elif kind == "integral_force":
            j = int(law.joint_idx[0])
            w = _CRITICAL_SETTLING / T
            values[f"{key}.beta"] = _round(margin * max(need_all[j], 1e-3))
            values[f"{key}.gamma"] = _round(w * w / law_spec.k)
            values[f"{key}.mu"] = _round(2.0 * w)
            values[f"{key}.lam"] = _round(20.0 / T)
            notes.append(f"law {i} (integral_force on {law_spec.joint}): beta = {margin:g} "
                         f"(A+B) with A+B = {_round(need_all[j])}; critically damped: "
                         f"w = 5.83/T = {w:.4g} rad/s, gamma = w^2/k, mu = 2 w; lam = 20/T")
        elif kind in ("super_twisting", "super_twisting_force"):
            if R is None:
                R = disturbance_rate_of(spec, built.plant)
            L, jumps = super_twisting_bound(built.controller_model, law, A, B, R,
                                            q0=built.q0)
            lam2 = np.maximum(1.1 * margin * L, jumps / (_JUMP_FRACTION * T))
            lam2 = np.maximum(lam2, 1e-3)
            lam1 = 1.5 * np.sqrt(lam2 / 1.1)  # Levant's proportion, lambda1^2 / lambda2
            if kind == "super_twisting":
                values[f"{key}.mu"] = [_round(4.0 / T)] * law.n
                values[f"{key}.lambda1"] = [_round(x) for x in lam1]
                values[f"{key}.lambda2"] = [_round(x) for x in lam2]
                what = f"super_twisting on {', '.join(law.joint_names)}"
                extra = "mu = 4/T"
            else:
                w = _CRITICAL_SETTLING / T
                values[f"{key}.gamma"] = _round(w * w / law_spec.k)
                values[f"{key}.mu"] = _round(2.0 * w)
                values[f"{key}.lambda1"] = _round(float(lam1[0]))
                values[f"{key}.lambda2"] = _round(float(lam2[0]))
                what = f"super_twisting_force on {law_spec.joint}"
                extra = "critically damped: w = 5.83/T, gamma = w^2/k, mu = 2 w"
            notes.append(f"law {i} ({what}): L = {[_round(x) for x in L]}, friction jump "
                         f"|W^-1| 2B = {[_round(x) for x in jumps]}; lambda2 = "
                         f"max({1.1 * margin:.3g} L, jump / ({_JUMP_FRACTION:g} T)), "
                         f"lambda1 = 1.5 sqrt(lambda2 / 1.1); {extra}")
        else:
            notes.append(f"law {i} ({kind}): no formula here, its gains are left as given")
    try:
        sug_spec, sug_path = load_scenario(name, [*sets, *(
            f"{k}={toml_value(v)}" for k, v in values.items())])
    except ScaraPinError as exc:
        raise ScenarioError(f"the suggested gains are refused by the scenario: {exc}") from None
    sug_built = build(sug_spec, sug_path.parent)
    report = sliding_report(sug_built, *bounds_of(sug_spec, sug_built.plant))
    return Suggestion(str(path), list(sets), values, notes, report, T, float(margin))


def write_suggestion(suggestion: Suggestion, out: str | os.PathLike[str], *,
                     force: bool = False) -> Path:
    """Write the scenario with the suggested gains as a TOML file.

    Parameters
    ----------
    suggestion : Suggestion
    out : path
        The file to write.
    force : bool, optional
        Overwrite an existing file.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    ScaraPinError
        ``out`` exists (without ``force``).
    """
    path = Path(out)
    if path.exists() and not force:
        raise ScaraPinError(f"'{path}' exists; choose another --out or pass --force")
    comment = (f"{Path(suggestion.scenario_path).name} with gains suggested by scara-pin "
               f"suggest-gains (settling time {suggestion.settling_time:g} s, margin "
               f"{suggestion.margin:g}):\n" + "; ".join(suggestion.assignments()))
    text = scenario_with(suggestion.scenario_path, suggestion.sets, suggestion.values,
                         comment)
    atomic_write_text(path, text)
    load_scenario(path)
    return path

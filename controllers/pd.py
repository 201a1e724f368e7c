r"""Computed-torque PD, the baseline (and the ``hold`` law of scenarios)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from scara_pin.control import LoweredLaw
from scara_pin.engines.registry import law_kernel
from scara_pin.jit import inline_jit
from scara_pin.model import RobotModel

from .base import JointLaw, gains
from .sliding import joint_error_kernel
from .trajectory import Trajectory

__all__ = ["ComputedTorquePD", "pd_kernel"]


@law_kernel
@inline_jit
def pd_kernel(t, T, q, v, M, Minv, ref, frame, p, ip, st, so, log, lo, work, a,
              extra):  # pragma: no cover - compiled
    """Computed-torque PD, the kernel of :class:`ComputedTorquePD`:
    ``a_J = qdd_d - Kp e - Kd edot``.

    ``ip = [n, joints (n), configuration indices (n), continuous (n)]``,
    ``p = [kp (n), kd (n)]``; log ``q_des``.
    """
    n = ip[0]
    for i in range(n):
        j = ip[1 + i]
        e = joint_error_kernel(q, ip[1 + n + i], ip[1 + 2 * n + i] == 1, ref[0, i])
        a[j] += ref[2, i] - p[i] * e - p[n + i] * (v[j] - ref[1, i])
        log[lo[0] + j] = ref[0, i]
    return 0


class ComputedTorquePD(JointLaw):
    r"""Computed-torque PD baseline: ``tau = RNEA(q, qdot, qddot_d - Kp e - Kd edot)``.

    ``e`` is :meth:`~scara_pin.controllers.JointLaw.position_error` (a continuous joint's
    angle error wrapped to (-pi, pi]).  It has no memory; it logs ``q_des`` on its joints.

    Parameters
    ----------
    model : RobotModel
        The controller's model.
    trajectory : Trajectory
        Desired positions of the controlled joints.
    joints : sequence of str, optional
        Controlled joints (default: all).
    kp, kd : float or array_like
        Positive gains [1/s^2, 1/s].
    """

    def __init__(
        self,
        model: RobotModel,
        trajectory: Trajectory,
        *,
        joints: Sequence[str] | None = None,
        kp: Any,
        kd: Any,
    ) -> None:
        super().__init__(model, joints)
        self.kp = gains(kp, self.n, "kp")
        self.kd = gains(kd, self.n, "kd")
        self._follow(trajectory)
        self.log_shapes = {"q_des": (self.nv,)}

    def lower_law(self) -> LoweredLaw:
        """The PD's kernel (:func:`pd_kernel`) and numbers.

        Returns
        -------
        LoweredLaw
        """
        ip = np.concatenate([[self.n], self.joint_arrays()]).astype(np.int64)
        return LoweredLaw(self, pd_kernel, self.joint_idx.astype(np.int64),
                          np.concatenate([self.kp, self.kd]), ip, reference=self.trajectory,
                          compiled_reference=self.trajectory.lower())

    def describe(self) -> dict[str, Any]:
        """A JSON-serialisable description.

        Returns
        -------
        dict
        """
        return {"law": "ComputedTorquePD", "joints": list(self.joint_names),
                "kp": self.kp.tolist(), "kd": self.kd.tolist(),
                "trajectory": self.trajectory.description}

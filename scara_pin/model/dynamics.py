"""Fast, unchecked rigid-body dynamics: thin wrappers of Pinocchio for the hot loops.

Every function takes ``(model, data, ...)`` in Pinocchio's style: a ``pinocchio.Model``,
a ``pinocchio.Data`` workspace of that model (see :meth:`scara_pin.RobotModel.create_data`)
and float vectors of the right sizes.  Nothing is checked: the callers (the plant, the
laws, :class:`scara_pin.RobotModel`'s checked methods) check shapes once, outside their
loops.  Every result is a new array owned by the caller, never a view of ``data``.

Pinocchio's CRBA (and ``computeMinverse``) fill only the upper triangle of the matrix in
some versions.  Whether a model needs the fix-up (:func:`symmetrize_upper`) is found out
once per model, at its first use, and remembered for as long as the model lives.
"""

from __future__ import annotations

import weakref
from typing import NamedTuple

import numpy as np
import pinocchio as pin

__all__ = [
    "aba",
    "gravity",
    "mass_matrices",
    "mass_matrix",
    "minverse",
    "nonlinear_effects",
    "rnea",
    "rnea_into",
    "share_facts",
    "symmetrize_upper",
]


def symmetrize_upper(M: np.ndarray) -> np.ndarray:
    """The symmetric matrix whose upper triangle is that of ``M`` (the lower is ignored).

    Parameters
    ----------
    M : numpy.ndarray, shape (n, n)
        A matrix whose upper triangle (diagonal included) holds the values.

    Returns
    -------
    numpy.ndarray, shape (n, n)
        A new array, ``triu(M) + triu(M, 1).T``.
    """
    upper = np.triu(M)
    return upper + np.triu(M, 1).T


class _ModelFacts(NamedTuple):
    """What this module remembers about one ``pinocchio.Model``."""

    ref: weakref.ref  # the model (the cache is keyed by id, which only lives as long)
    crba_upper_only: bool  # pin.crba leaves the lower triangle unfilled
    minv_upper_only: bool  # pin.computeMinverse leaves the lower triangle unfilled
    zero_v: np.ndarray  # a read-only zero velocity/acceleration, shape (nv,)


_FACTS: dict[int, _ModelFacts] = {}


def _forget(key: int, ref: weakref.ref) -> None:
    facts = _FACTS.get(key)
    if facts is not None and facts.ref is ref:
        del _FACTS[key]


def _facts(model: pin.Model) -> _ModelFacts:
    """The facts about ``model``, found out at its first use (probes on a fresh Data)."""
    key = id(model)
    facts = _FACTS.get(key)
    if facts is not None and facts.ref() is model:
        return facts
    data = model.createData()
    # a generic configuration, valid for any joint type, where couplings are non-zero
    q = pin.integrate(model, pin.neutral(model), np.linspace(0.3, 0.7, model.nv))
    M = pin.crba(model, data, q)
    Minv = pin.computeMinverse(model, data, q)
    zero_v = np.zeros(model.nv)
    zero_v.setflags(write=False)
    ref = weakref.ref(model, lambda r, key=key: _forget(key, r))
    facts = _ModelFacts(
        ref,
        crba_upper_only=not np.array_equal(M, M.T),
        minv_upper_only=not np.array_equal(Minv, Minv.T),
        zero_v=zero_v,
    )
    _FACTS[key] = facts
    return facts


def share_facts(model: pin.Model, like: pin.Model) -> None:
    """Let ``model``, a copy of ``like`` with other numbers (its joints, and so what
    Pinocchio's algorithms fill, are ``like``'s), use ``like``'s facts without probing.

    A sweep's model variants (:mod:`scara_pin.model.inertial_update`) are such copies:
    probing each (a fresh Data, a CRBA and an inverse) cost 0.1 ms a sample.

    Parameters
    ----------
    model, like : pinocchio.Model
        With the same joints (their kinds, placements' parents and sizes).
    """
    if (model.njoints != like.njoints or model.nv != like.nv or model.nq != like.nq
            or list(model.parents) != list(like.parents)
            or [j.shortname() for j in model.joints] != [j.shortname() for j in like.joints]):
        return  # not such a copy: probed at its first use
    base = _facts(like)
    key = id(model)
    ref = weakref.ref(model, lambda r, key=key: _forget(key, r))
    _FACTS[key] = base._replace(ref=ref)


def mass_matrix(model: pin.Model, data: pin.Data, q: np.ndarray) -> np.ndarray:
    """Joint-space inertia matrix M(q) by CRBA, symmetric.

    Parameters
    ----------
    model : pinocchio.Model
        The robot.
    data : pinocchio.Data
        A workspace of ``model``.
    q : numpy.ndarray, shape (nq,)
        Configuration.

    Returns
    -------
    numpy.ndarray, shape (nv, nv)
    """
    M = pin.crba(model, data, q)
    return symmetrize_upper(M) if _facts(model).crba_upper_only else M.copy()


def mass_matrices(model: pin.Model, data: pin.Data, qs: np.ndarray) -> np.ndarray:
    """:func:`mass_matrix` at each of several configurations, in one call.

    Parameters
    ----------
    model : pinocchio.Model
    data : pinocchio.Data
        A workspace of ``model``.
    qs : numpy.ndarray, shape (N, nq)
        Configurations, one per row.

    Returns
    -------
    numpy.ndarray, shape (N, nv, nv)
        ``M(qs[k])`` in row ``k``, the same numbers as :func:`mass_matrix` gives.
    """
    out = np.empty((qs.shape[0], model.nv, model.nv))
    for k in range(qs.shape[0]):
        out[k] = pin.crba(model, data, qs[k])
    if _facts(model).crba_upper_only:  # copy the upper triangle onto the lower
        lower = np.tril_indices(model.nv, -1)
        out[:, lower[0], lower[1]] = out[:, lower[1], lower[0]]
    return out


def minverse(model: pin.Model, data: pin.Data, q: np.ndarray) -> np.ndarray:
    """Inverse of the joint-space inertia matrix M(q)^-1 (``computeMinverse``), symmetric.

    Parameters
    ----------
    model : pinocchio.Model
        The robot.
    data : pinocchio.Data
        A workspace of ``model``.
    q : numpy.ndarray, shape (nq,)
        Configuration.

    Returns
    -------
    numpy.ndarray, shape (nv, nv)
    """
    Minv = pin.computeMinverse(model, data, q)
    return symmetrize_upper(Minv) if _facts(model).minv_upper_only else Minv.copy()


def rnea(
    model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray, a: np.ndarray
) -> np.ndarray:
    """Inverse dynamics tau = M(q) a + C(q, v) v + g(q) by RNEA.

    Parameters
    ----------
    model : pinocchio.Model
        The robot.
    data : pinocchio.Data
        A workspace of ``model``.
    q : numpy.ndarray, shape (nq,)
        Configuration.
    v : numpy.ndarray, shape (nv,)
        Velocity.
    a : numpy.ndarray, shape (nv,)
        Acceleration.

    Returns
    -------
    numpy.ndarray, shape (nv,)
        A copy (not ``data.tau``).
    """
    return pin.rnea(model, data, q, v, a).copy()


def rnea_into(
    model: pin.Model,
    data: pin.Data,
    q: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    out: np.ndarray,
) -> np.ndarray:
    """Inverse dynamics by RNEA, written into a preallocated buffer.

    Parameters
    ----------
    model : pinocchio.Model
        The robot.
    data : pinocchio.Data
        A workspace of ``model``.
    q : numpy.ndarray, shape (nq,)
        Configuration.
    v : numpy.ndarray, shape (nv,)
        Velocity.
    a : numpy.ndarray, shape (nv,)
        Acceleration.
    out : numpy.ndarray, shape (nv,)
        Where to write tau.

    Returns
    -------
    numpy.ndarray, shape (nv,)
        ``out``.
    """
    out[:] = pin.rnea(model, data, q, v, a)
    return out


def nonlinear_effects(
    model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray
) -> np.ndarray:
    """C(q, v) v + g(q): RNEA at zero acceleration.

    This is ``rnea(model, data, q, v, 0)`` to the last bit, which
    ``pinocchio.nonLinearEffects`` (an equal value, other roundings) is not.

    Parameters
    ----------
    model : pinocchio.Model
        The robot.
    data : pinocchio.Data
        A workspace of ``model``.
    q : numpy.ndarray, shape (nq,)
        Configuration.
    v : numpy.ndarray, shape (nv,)
        Velocity.

    Returns
    -------
    numpy.ndarray, shape (nv,)
    """
    return pin.rnea(model, data, q, v, _facts(model).zero_v).copy()


def gravity(model: pin.Model, data: pin.Data, q: np.ndarray) -> np.ndarray:
    """Generalized gravity g(q), the torque that holds the robot still.

    Parameters
    ----------
    model : pinocchio.Model
        The robot.
    data : pinocchio.Data
        A workspace of ``model``.
    q : numpy.ndarray, shape (nq,)
        Configuration.

    Returns
    -------
    numpy.ndarray, shape (nv,)
    """
    return pin.computeGeneralizedGravity(model, data, q).copy()


def aba(
    model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray, tau: np.ndarray
) -> np.ndarray:
    """Forward dynamics a = M(q)^-1 (tau - C(q, v) v - g(q)) by ABA.

    Parameters
    ----------
    model : pinocchio.Model
        The robot.
    data : pinocchio.Data
        A workspace of ``model``.
    q : numpy.ndarray, shape (nq,)
        Configuration.
    v : numpy.ndarray, shape (nv,)
        Velocity.
    tau : numpy.ndarray, shape (nv,)
        Joint torques (forces for prismatic joints).

    Returns
    -------
    numpy.ndarray, shape (nv,)
    """
    return pin.aba(model, data, q, v, tau).copy()

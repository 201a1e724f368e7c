"""The robot models of a sweep's samples, each URDF and structure parsed once.

:class:`ModelCache` is what a sweep's worker (:mod:`scara_pin.app.sweep.cache`) and the
sweep's plan (:func:`scara_pin.app.sweep.plan.plan_sweep`, trying one value of each varied
key) build their models with: a sample whose overrides change link inertials only gets
its model through :class:`scara_pin.model.inertial_update.InertialVariants`, bit for bit
the model the URDF route builds, and without yourdfpy where no structural override is
applied.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from scara_pin.errors import ScaraPinError
from scara_pin.model import RobotModel
from scara_pin.model.inertial_update import InertialVariants, may_be_inertial, split_overrides

from ..build import _robot
from ..schema import RobotSpec

__all__ = ["ModelCache"]

#: Models (and sliding reports) a worker keeps by their exact key, the latest used.
_KEEP = 16


def _json(value: Any) -> str:
    """An exact text key of TOML-like data (its numbers by ``repr``, which round-trips)."""
    return repr(value)


class _Recent(OrderedDict):
    """A small mapping of the most recently used entries."""

    def get_recent(self, key: Any) -> Any:
        value = self.get(key)
        if value is not None:
            self.move_to_end(key)
        return value

    def put(self, key: Any, value: Any) -> None:
        self[key] = value
        self.move_to_end(key)
        while len(self) > _KEEP:
            self.popitem(last=False)


class ModelCache:
    """The robot models of one worker, as :func:`scara_pin.app.build.build` asks for them.

    Call it as ``build``'s ``models``: ``cache(robot_spec, overrides, base_dir)`` returns
    the model :func:`scara_pin.app.build._robot` would build, reusing a model of the same
    URDF and structural overrides (parsed once) when only link inertials differ.

    Attributes
    ----------
    full_builds : int
        Models built from the URDF (a new source or structure, or a variant the arrays
        cannot make).
    variants : int
        Models made through the arrays of a model already built.
    """

    def __init__(self) -> None:
        self._recent = _Recent()
        self._plain: dict[Any, InertialVariants | None] = {}
        self._bases: dict[Any, InertialVariants | None] = {}
        self.full_builds = 0
        self.variants = 0

    def _full(self, spec: RobotSpec, overrides: Mapping[str, Any],
              base_dir: Path | None) -> RobotModel:
        self.full_builds += 1
        return _robot(spec, overrides, base_dir)

    def _routes(self, source: Any, spec: RobotSpec, base_dir: Path | None,
                structural: Mapping[str, Any] | None) -> InertialVariants | None:
        """The parsed base of ``spec``'s URDF with ``structural`` (None: no overrides)."""
        store = self._plain if structural is None else self._bases
        key = source if structural is None else (source, _json(list(structural.items())))
        if key not in store:
            try:
                model = self._full(spec.model_copy(update={"overrides": dict(structural or {})}),
                                   {}, base_dir)
                xml, where = model._source or (None, "")
                store[key] = None if xml is None else InertialVariants(
                    xml, dict(structural or {}), model, where)
            except ScaraPinError:
                store[key] = None  # the full route reports it, sample by sample
        return store[key]

    def __call__(self, spec: RobotSpec, overrides: Mapping[str, Any],
                 base_dir: Path | None) -> RobotModel:
        """The model of ``spec`` with ``overrides`` (on top of the spec's own).

        Parameters
        ----------
        spec : RobotSpec
            The scenario's ``robot`` table.
        overrides : mapping
            The plant's or the controller's overrides.
        base_dir : path or None
            The scenario file's folder.

        Returns
        -------
        RobotModel

        Raises
        ------
        ScaraPinError
            As :func:`scara_pin.app.build.build` raises it for the same scenario.
        """
        merged = {**spec.overrides, **overrides}
        source = (spec.urdf, spec.gravity, spec.mimic, str(base_dir))
        key = (source, _json(list(merged.items())))
        hit = self._recent.get_recent(key)
        if hit is not None:
            return hit
        model = self._variant(source, spec, merged, base_dir)
        if model is None:
            model = self._full(spec, overrides, base_dir)
        self._recent.put(key, model)
        return model

    def _variant(self, source: Any, spec: RobotSpec, merged: dict[str, Any],
                 base_dir: Path | None) -> RobotModel | None:
        if not any(may_be_inertial(k) for k in merged):
            return None  # no link-inertial override: the full route, no URDF parsed twice
        plain = self._routes(source, spec, base_dir, None)
        if plain is None:
            return None
        structural, inertial = split_overrides(plain.urdf, merged)
        if not inertial:
            return None
        routes = self._routes(source, spec, base_dir, structural) if structural else plain
        if routes is None:
            return None
        try:
            model = routes.variant(inertial, merged)
        except ScaraPinError:
            return None  # the full route raises it, with the same words
        if model is not None:
            self.variants += 1
        return model

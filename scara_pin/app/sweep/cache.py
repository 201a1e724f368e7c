"""What a sweep's worker builds once and reuses for every sample it runs.

A sample differs from the others only in the numbers it varies, so a worker
(:class:`SampleRunner`, one per process or thread) keeps:

* the scenario file's data with the fixed ``--set`` assignments applied, read and
  validated once (a sample applies its seed and varied values to it and validates the
  result, as :func:`scara_pin.app.scenario.load_scenario` does);
* the robot models (:class:`ModelCache`): each URDF with its structural overrides is parsed
  once; a sample whose overrides change link inertials only (``plant.overrides.link3.mass``)
  gets its model from that one through the model's arrays
  (:class:`scara_pin.model.inertial_update.InertialVariants`), bit for bit the model the
  URDF route builds;
* the controller and its laws (:class:`ControllerCache`), keyed by everything they are
  built from, on the same controller model: a sample that varies the plant alone (its
  friction, a link's mass) runs the laws the previous one built;
* the sliding conditions' report (:class:`SlidingCache`), keyed by everything it is
  computed from (the robot, the controller's overrides and laws, the contacts, the initial
  state, the bounds);
* the lowering of each controller it built and the loop arrays of its first run
  (:class:`~scara_pin.engines.compiled.LoweringMemo`): the controllers are the cache's
  own, never changed, so a later sample's run starts from copies of those arrays.

Anything the fast route cannot make the same way is made the old way: a row never depends
on the route, nor on the other samples the worker ran before.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from scara_pin.engines.compiled import LoweringMemo, reusing_lowerings
from scara_pin.errors import ScaraPinError
from scara_pin.model import RobotModel
from scara_pin.simulate import build_loop

from ..build import Built, build
from ..runner import simulate_scenario, sliding_report
from ..scenario import load_scenario, validate_scenario
from ..setlang import apply_sets
from .models import _KEEP, ModelCache, _Recent
from .plan import _base_data, toml_value

__all__ = ["ControllerCache", "ModelCache", "SampleRunner", "SlidingCache"]

class ControllerCache:
    """The controllers of one worker's samples, built once per key and controller model.

    Call it as :func:`scara_pin.app.build.build`'s ``controllers``.  A law holds its
    parameters only (a run's state is made fresh by ``initial_state``), so a controller
    built for the same key on the same model object runs a sample as a new one would.

    Attributes
    ----------
    built : int
        Controllers built (the others were found).
    """

    def __init__(self) -> None:
        self._recent = _Recent()
        self.built = 0

    def __call__(self, key: tuple, model: RobotModel, make: Any) -> tuple:
        """``make()``'s controller and laws, or those made for ``key`` on ``model``.

        Parameters
        ----------
        key : tuple
            Everything the laws are built from but the model.
        model : RobotModel
            The controller's model (the same object: the model cache's).
        make : callable
            Builds ``(controller, laws)``.

        Returns
        -------
        tuple
            ``(controller, laws)``.
        """
        hit = self._recent.get_recent(key)
        if hit is not None and hit[0] is model:
            return hit[1]
        made = make()
        self.built += 1
        self._recent.put(key, (model, made))
        return made


class SlidingCache:
    """The sliding conditions' report of one worker's samples, computed once per key.

    Call it as :func:`scara_pin.app.runner.simulate_scenario`'s ``sliding``.  The key is
    everything the report is computed from: the robot, the controller (overrides, laws,
    discretisation), the contacts (a task law's), the control period, the initial state
    and the bounds A and B.

    Attributes
    ----------
    computed : int
        Reports computed (the others were found).
    """

    def __init__(self) -> None:
        self._recent = _Recent()
        # what no gain changes (the inertia the laws see along their trajectories): a
        # sample with other gains computes its report without it
        self._memo: dict[Any, Any] = {}
        self.computed = 0

    def __call__(self, built: Built, A: np.ndarray, B: np.ndarray) -> Any:
        """The report of ``built`` with bounds ``A``, ``B``.

        Parameters
        ----------
        built : Built
        A, B : numpy.ndarray
            Disturbance and friction bounds per joint.

        Returns
        -------
        SlidingReport
        """
        sc = built.scenario
        key = (sc.robot.model_dump_json(), sc.controller.model_dump_json(),
               tuple(c.model_dump_json() for c in sc.plant.contacts),
               repr((sc.dt, sc.control_period)),
               *(np.asarray(x, dtype=float).tobytes() for x in (built.q0, built.v0, A, B)))
        hit = self._recent.get_recent(key)
        if hit is None:
            hit = sliding_report(built, A, B, self._memo)
            self.computed += 1
            self._recent.put(key, hit)
        return hit


class SampleRunner:
    """Runs the samples of one sweep in one process or thread, building once what they
    share.

    Parameters
    ----------
    scenario_path : str
        The scenario file (or packaged name).
    sets : sequence of str
        The fixed ``--set`` assignments of every sample.

    Attributes
    ----------
    models : ModelCache
    controllers : ControllerCache
    sliding : SlidingCache
    lowerings : LoweringMemo
        The lowerings of :attr:`controllers`' controllers.
    """

    def __init__(self, scenario_path: str, sets: Sequence[str]) -> None:
        self.scenario_path = scenario_path
        self.sets = tuple(sets)
        self.models = ModelCache()
        self.controllers = ControllerCache()
        self.sliding = SlidingCache()
        self.lowerings = LoweringMemo(keep=_KEEP)
        try:
            _, self._path = load_scenario(scenario_path, self.sets)
            self._data: dict[str, Any] | None = _base_data(self._path, self.sets)
        except ScaraPinError:
            self._data = None  # every sample fails as the file does: load it each time

    def scenario(self, seed: int, values: Mapping[str, Any]) -> tuple[Any, Path]:
        """The scenario of one sample (its seed and varied values on the fixed ones).

        Parameters
        ----------
        seed : int
        values : mapping
            Varied key -> value.

        Returns
        -------
        scenario : Scenario
        path : pathlib.Path

        Raises
        ------
        ScenarioError
            As :func:`scara_pin.app.scenario.load_scenario` raises it for the sample.
        """
        assigns = [f"seed={seed}", *(f"{k}={toml_value(v)}" for k, v in values.items())]
        if self._data is None:
            return load_scenario(self.scenario_path, [*self.sets, *assigns])
        return validate_scenario(apply_sets(self._data, assigns),
                                 f"'{self._path.name}'"), self._path

    def build_loop(self, seed: int, values: Mapping[str, Any],
                   notify: Any = None, load: bool = False) -> str:
        """Build the compiled loop one sample's runs need (:func:`scara_pin.simulate`'s
        :func:`~scara_pin.simulate.build_loop`), unless the scenario runs on another engine.

        Parameters
        ----------
        seed : int
        values : mapping
        notify : callable, optional
            Told in one line when a compilation starts.
        load : bool, optional
            Load a loop found in numba's cache (for workers forked from this process).

        Returns
        -------
        str
            As :func:`~scara_pin.simulate.build_loop`, or ``"engine '...'"`` when the
            scenario's engine compiles nothing.

        Raises
        ------
        ScaraPinError
            The sample cannot be built (its row will say so).
        """
        scenario, path = self.scenario(seed, values)
        if scenario.engine not in ("auto", "compiled"):
            return f"engine '{scenario.engine}'"
        built = build(scenario, path.parent, models=self.models, controllers=self.controllers)
        with reusing_lowerings(self.lowerings):
            return build_loop(built.plant, built.controller, built.q0, built.v0,
                              dt=scenario.dt, control_period=built.control_period,
                              notify=notify, load=load)

    def simulate(self, seed: int, values: Mapping[str, Any],
                 memory_limit: float | None = None, **kwargs: Any) -> tuple[Any, dict, Built]:
        """Simulate one sample as :func:`scara_pin.app.runner.simulate_scenario`.

        Parameters
        ----------
        seed : int
        values : mapping
        memory_limit : float, optional
        **kwargs
            Passed to :func:`simulate_scenario`.

        Returns
        -------
        result : SimResult
        summary : dict
        built : Built
        """
        scenario, path = self.scenario(seed, values)
        with reusing_lowerings(self.lowerings):
            return simulate_scenario(scenario, path.parent, progress=False,
                                     memory_limit=memory_limit, models=self.models,
                                     controllers=self.controllers, sliding=self.sliding,
                                     **kwargs)

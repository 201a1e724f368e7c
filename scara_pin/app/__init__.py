"""The application layer: scenarios, the runner, sweeps, gain tuning, metrics and the
command line.

The one place that wires the core (:mod:`scara_pin`), the laws
(:mod:`scara_pin.controllers`) and the visualisation (:mod:`scara_pin.viz`) together.
Nothing below it imports it.
"""

"""The exact set-valued solvers: one piece of code for Coulomb friction and the implicit
sliding-mode laws (:mod:`~scara_pin.solvers.setvalued`)."""

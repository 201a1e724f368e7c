"""The engines that run a closed loop: the reference (a Python loop around Pinocchio) and
the compiled one (numba), with the compiled rigid-body dynamics and frame kinematics."""

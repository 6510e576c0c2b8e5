"""Independent implementations of the platoon closed loop in third-party DDE solvers."""

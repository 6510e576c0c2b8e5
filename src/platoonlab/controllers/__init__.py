"""Controllers: the seed's consensus law (eq. 13/14, in the simulation kernels) and documented baselines."""

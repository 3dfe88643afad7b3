"""Simulations that drive the controllers: a perfectly tracked point mass here; the MuJoCo
harness of the manipulation scenarios joins it."""

"""secmpc-casadi: Sequence-of-Constraints MPC with CasADi-generated solvers."""

__version__ = "0.1.0"

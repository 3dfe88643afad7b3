"""Feature library: CasADi expressions of configurations and parameters.

One module per family: :mod:`.frames` (frame positions, axes, relative poses),
:mod:`.geometry` (scalar products, alignment, planar directions), :mod:`.distances`
(signed distances between primitive shapes, point-on-box-face contact) and
:mod:`.sequence` (constancy between waypoints, joint limits). Features take the
:class:`~secmpc_casadi.symbols.Symbols` of a configuration, or plain CasADi vectors, and
return CasADi expressions that constraint factories combine.
"""

from secmpc_casadi.features import distances, frames, geometry, sequence
from secmpc_casadi.features.sequence import constancy, joint_limits

__all__ = ["constancy", "distances", "frames", "geometry", "joint_limits", "sequence"]

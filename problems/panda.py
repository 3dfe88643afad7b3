"""The Franka Panda of the manipulation tasks: its home pose and kinematic models."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

import secmpc_casadi as sm

#: Panda "ready" pose, the home (and start) of every Panda task [rad].
PANDA_HOME = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])

#: Finger joints closed on a 4 cm object (the stick of the pushing task) [m].
FINGERS_ON_STICK = {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02}
#: Finger joints fully open [m].
FINGERS_OPEN = {"panda_finger_joint1": 0.04, "panda_finger_joint2": 0.04}

#: The tool centre point between the fingertips.
TCP = "panda_hand_tcp"


def panda_kinematics(locked_fingers: Mapping[str, float]) -> sm.Kinematics:
    """The 7-dof arm from example-robot-data's URDF, the fingers locked at these openings."""
    return sm.Kinematics.from_urdf(
        sm.example_robot_urdf("panda"), locked_joints=dict(locked_fingers)
    )

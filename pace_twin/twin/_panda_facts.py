"""Franka Emika Panda numbers (docs/workcell.md): kinematics, joint limits, masses, gripper, home pose.

The one place these numbers live in code: ``assets/panda/make_panda.py`` builds the MJCF from them, the
robot adapter (``pace_twin.twin.robot``) and the motion planner (``pace_twin.twin.motion``) read the
velocity, acceleration and jerk limits that MJCF cannot hold.
"""

from __future__ import annotations

import numpy as np

#: Modified DH (Craig) rows ``(a, d, alpha)`` for joints 1..7 and the flange (m, rad):
#: frame i from frame i-1 is RotX(alpha) TransX(a) RotZ(q_i) TransZ(d).
DH = np.array(
    [
        [0.0, 0.333, 0.0],
        [0.0, 0.0, -np.pi / 2],
        [0.0, 0.316, np.pi / 2],
        [0.0825, 0.0, np.pi / 2],
        [-0.0825, 0.384, -np.pi / 2],
        [0.0, 0.0, np.pi / 2],
        [0.088, 0.0, np.pi / 2],
    ]
)
FLANGE_D = 0.107  # m, along the joint-7 axis

Q_MIN = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])  # rad
Q_MAX = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])  # rad
V_MAX = np.array([2.1750, 2.1750, 2.1750, 2.1750, 2.6100, 2.6100, 2.6100])  # rad/s
A_MAX = np.array([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0])  # rad/s^2
J_MAX = np.array([7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0])  # rad/s^3
TAU_MAX = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0])  # Nm

#: Identified link masses, link0 .. link7 (kg).
LINK_MASSES = np.array([0.630, 4.971, 0.647, 3.229, 3.588, 1.226, 1.667, 0.736])
HAND_MASS = 0.73  # kg, hand and fingers together
HAND_YAW = -np.pi / 4  # the hand sits on the flange rotated about the flange z axis (rad)
TCP_OFFSET = 0.103  # fingertip centre beyond the flange, along the flange z axis (m)
GRIPPER_STROKE = 0.08  # full opening between the fingers (m); each finger travels half
GRIPPER_FORCE = 70.0  # continuous grasp force (N)

#: Home ("ready") pose (rad).
HOME_Q = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])

#: Upper bound on the distance from the shoulder (the joint-2 origin, 0.333 m above the base) to the TCP,
#: m: the sum of the DH link lengths beyond it, the flange and the TCP offset (triangle inequality).
SHOULDER_TO_TCP_MAX = float(np.hypot(DH[2:, 0], DH[2:, 1]).sum() + FLANGE_D + TCP_OFFSET)

"""Names, index arrays and physical limits of the Cassie model in `assets/cassie/`.

Everything here is static Python / NumPy data (never a pytree leaf). The qpos layout
(35 numbers) is: pelvis xyz (3), pelvis quaternion wxyz (4), then 14 per leg in the
order hip roll, hip yaw, hip pitch, achilles-rod quaternion (4), knee, shin, tarsus,
heel spring, foot crank, plantar rod, foot. The qvel layout (32) is the same with 3
numbers for every quaternion (pelvis: linear xyz then angular xyz in the body frame).
`tests/test_model.py` checks every index below against the MJCF.
"""

from pathlib import Path

import numpy as np

ASSETS_DIR = Path(__file__).resolve().parents[2] / "assets" / "cassie"
#: MJX training model: feet-only contacts, Newton solver, larger timestep.
MJX_MODEL_XML = ASSETS_DIR / "cassie_mjx.xml"
#: Full-fidelity model: all link collisions, 2 kHz, PGS, for validation and rendering.
FULL_MODEL_XML = ASSETS_DIR / "cassie_full.xml"

NQ = 35
NV = 32
NU = 10
TOTAL_MASS_KG = 33.312

LEGS = ("left", "right")
#: Actuated joints of one leg, in motor order.
LEG_MOTOR_JOINTS = ("hip-roll", "hip-yaw", "hip-pitch", "knee", "foot")
MOTOR_JOINTS = tuple(f"{leg}-{j}" for leg in LEGS for j in LEG_MOTOR_JOINTS)
NUM_LEG_MOTORS = len(LEG_MOTOR_JOINTS)

#: qpos / qvel addresses of the 10 actuated joints (left leg first).
MOTOR_QPOS_IDX = np.array([7, 8, 9, 14, 20, 21, 22, 23, 28, 34])
MOTOR_QVEL_IDX = np.array([6, 7, 8, 12, 18, 19, 20, 21, 25, 31])
#: Passive spring joints: shin (knee spring) and heel spring, left then right.
SPRING_QPOS_IDX = np.array([15, 17, 29, 31])

PELVIS_QUAT_QPOS = slice(3, 7)
PELVIS_ANGVEL_QVEL = slice(3, 6)

#: Motor gear ratios and motor-side control limits from the reference MJCF.
MOTOR_GEAR = np.array([25.0, 25.0, 16.0, 16.0, 50.0] * 2)
MOTOR_CTRL_LIMIT = np.array([4.5, 4.5, 12.2, 12.2, 0.9] * 2)
#: Joint-side torque limits (N·m) = gear × ctrlrange: 112.5/112.5/195.2/195.2/45.
JOINT_TORQUE_LIMIT_NM = MOTOR_GEAR * MOTOR_CTRL_LIMIT

#: Joint ranges of the actuated joints (rad), from the MJCF, left leg. The right leg
#: mirrors hip roll (sign flip). Hip yaw is symmetric.
LEFT_MOTOR_RANGE_RAD = np.array(
    [
        [-0.2618, 0.3927],  # hip roll
        [-0.3927, 0.3927],  # hip yaw
        [-0.8727, 1.3963],  # hip pitch
        [-2.8623, -0.6458],  # knee
        [-2.4435, -0.5236],  # foot
    ]
)

#: Per-leg sign that maps a "left" convention joint angle onto the right leg:
#: hip roll and hip yaw flip sign, pitch/knee/foot do not.
MIRROR_SIGN = np.array([-1.0, -1.0, 1.0, 1.0, 1.0])

#: Sites at the foot (midpoint between toe and heel) used for foot positions.
FOOT_SITES = ("left-foot-pt", "right-foot-pt")
#: Toe and heel sites (ends of the foot capsule axis): left toe, left heel, right toe, right heel.
SOLE_SITES = ("left-toe", "left-heel", "right-toe", "right-heel")
#: Names of the foot collision geoms (kept in the MJX model).
FOOT_GEOMS = ("left-foot-collision", "right-foot-collision")
PELVIS_BODY = "cassie-pelvis"

#: Name of the standing keyframe used for resets.
HOME_KEYFRAME = "home"

"""Reduced-state quantities read off the simulator state, in pure jnp (MJX and C MuJoCo).

Functions take plain arrays (qpos [35], qvel [32], sole-point heights), so the same code
serves `mjx.Data`, `mujoco.MjData` and recorded trajectories.
"""

import jax.numpy as jnp

from hzd_mjx.cassie import constants as c
from hzd_mjx.hzd.controller import HZDObservation

#: Radius (m) of the foot collision capsule; sites sit on its axis.
FOOT_CAPSULE_RADIUS_M = 0.02


def quat_to_rpy(quat):
    """Unit quaternion wxyz [4] -> roll, pitch, yaw [3] (rad, ZYX convention)."""
    w, x, y, z = quat[0], quat[1], quat[2], quat[3]
    roll = jnp.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = jnp.arcsin(jnp.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    yaw = jnp.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return jnp.stack([roll, pitch, yaw])


def heading_frame_velocity(qvel, yaw):
    """World pelvis velocity (the slide joints) rotated into the yaw frame, [2] (m/s)."""
    vx, vy = qvel[0], qvel[1]
    cy, sy = jnp.cos(yaw), jnp.sin(yaw)
    return jnp.stack([cy * vx + sy * vy, -sy * vx + cy * vy])


def sole_heights(toe_heel_z):
    """Lowest sole point of each foot above the floor, [2] (m), from the z of the
    left toe, left heel, right toe, right heel sites [4]."""
    z = toe_heel_z.reshape(2, 2)
    return jnp.min(z, axis=1) - FOOT_CAPSULE_RADIUS_M


def hzd_observation(qpos, qvel, toe_heel_z, command) -> HZDObservation:
    """Everything the HZD controller reads, from the simulator state."""
    rpy = quat_to_rpy(qpos[c.PELVIS_QUAT_QPOS])
    return HZDObservation(
        joint_pos=qpos[c.MOTOR_QPOS_IDX],
        joint_vel=qvel[c.MOTOR_QVEL_IDX],
        rpy=rpy,
        rpy_rate=qvel[c.PELVIS_ANGVEL_QVEL],
        velocity=heading_frame_velocity(qvel, rpy[2]),
        foot_height=sole_heights(toe_heel_z),
        command=jnp.asarray(command, jnp.float32),
    )

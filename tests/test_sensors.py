"""Reduced-state quantities read off the simulator state (pure jnp): attitude, heading-frame
velocity, sole heights and the controller's observation."""

import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from hzd_mjx.cassie import constants as c
from hzd_mjx.cassie import sensors


def _quat(roll, pitch, yaw):
    """wxyz of yaw about z, then pitch about the new y, then roll about the new x (intrinsic
    z-y-x, MuJoCo's own conversion)."""
    quat = np.zeros(4)
    mujoco.mju_euler2Quat(quat, np.array([yaw, pitch, roll]), "zyx")
    return quat


@pytest.mark.parametrize("rpy", [(0.0, 0.0, 0.0), (0.1, -0.2, 0.3), (-0.4, 0.3, -2.5)])
def test_quat_to_rpy_inverts_zyx_euler(rpy):
    np.testing.assert_allclose(sensors.quat_to_rpy(jnp.asarray(_quat(*rpy))), rpy, atol=1e-6)


def test_attitude_sign_conventions():
    """+pitch is nose down, +roll lifts the left (+y) side (regulators.py relies on it)."""
    for angles, axis, expect in (((0.0, 0.2, 0.0), 0, "down"), ((0.2, 0.0, 0.0), 1, "up")):
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, _quat(*angles))
        body_axis_z = rot.reshape(3, 3)[2, axis]  # world z of the body's x (nose) / y (left)
        assert (body_axis_z < 0) if expect == "down" else (body_axis_z > 0)


def test_heading_frame_velocity_rotates_by_yaw():
    qvel = jnp.zeros(c.NV).at[0].set(1.0).at[1].set(0.5)
    np.testing.assert_allclose(sensors.heading_frame_velocity(qvel, 0.0), [1.0, 0.5], atol=1e-7)
    # Walking along world +y while facing +y is forward in the heading frame.
    qvel = jnp.zeros(c.NV).at[1].set(0.7)
    np.testing.assert_allclose(
        sensors.heading_frame_velocity(qvel, np.pi / 2), [0.7, 0.0], atol=1e-6
    )
    np.testing.assert_allclose(
        sensors.heading_frame_velocity(qvel, -np.pi / 2), [-0.7, 0.0], atol=1e-6
    )


def test_sole_heights_take_the_lower_end_of_each_capsule():
    z = jnp.array([0.05, 0.03, 0.10, 0.12])  # left toe, left heel, right toe, right heel
    expected = np.array([0.03, 0.10]) - sensors.FOOT_CAPSULE_RADIUS_M
    np.testing.assert_allclose(sensors.sole_heights(z), expected, atol=1e-7)


def test_hzd_observation_at_home(mj_model):
    data = mujoco.MjData(mj_model)
    mujoco.mj_resetDataKeyframe(mj_model, data, mj_model.key(c.HOME_KEYFRAME).id)
    data.qvel[0] = 0.3
    mujoco.mj_forward(mj_model, data)
    sole = [mj_model.site(n).id for n in c.SOLE_SITES]
    obs = sensors.hzd_observation(data.qpos, data.qvel, data.site_xpos[sole, 2], (0.5, -0.1))
    np.testing.assert_allclose(obs.joint_pos, data.qpos[c.MOTOR_QPOS_IDX], atol=1e-6)
    np.testing.assert_allclose(obs.joint_vel, data.qvel[c.MOTOR_QVEL_IDX], atol=1e-6)
    np.testing.assert_allclose(obs.rpy, 0.0, atol=1e-3)  # home stands level, facing +x
    np.testing.assert_allclose(obs.velocity, [0.3, 0.0], atol=1e-3)
    np.testing.assert_allclose(obs.foot_height, 0.0, atol=0.005)  # both feet on the floor
    np.testing.assert_allclose(obs.command, [0.5, -0.1], atol=1e-7)
    assert obs.command.dtype == jnp.float32

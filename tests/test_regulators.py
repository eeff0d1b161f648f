"""The HZD feedback regulators and the joint PD law (pure functions), and the joint-sign
geometry their docstring states, measured on the fixed-base model with C MuJoCo."""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from hzd_mjx.cassie import constants as c
from hzd_mjx.hzd import regulators as reg


def test_smoothstep_is_a_c1_ramp():
    x = jnp.linspace(-0.5, 1.5, 201)
    y = np.asarray(reg.smoothstep(x))
    assert y[0] == 0.0 and y[-1] == 1.0
    np.testing.assert_allclose(float(reg.smoothstep(0.5)), 0.5)
    assert np.all(np.diff(y) >= 0)
    slope = jax.grad(reg.smoothstep)
    for at in (0.0, 1.0):
        assert abs(float(slope(jnp.float32(at)))) < 1e-6  # flat at both ends: C1
    np.testing.assert_allclose(float(slope(jnp.float32(0.5))), 1.5, rtol=1e-6)


def test_foot_placement_steps_towards_the_velocity_error():
    kfp = jnp.array([0.3, 0.2])
    err = jnp.array([0.5, -0.4])  # faster than desired, drifting towards -y
    delta = np.asarray(reg.foot_placement(kfp, err, 1.0))
    dx, dy = 0.3 * 0.5, 0.2 * -0.4
    np.testing.assert_allclose(delta[reg.HIP_PITCH], dx / reg.LEG_LENGTH_M, rtol=1e-6)
    np.testing.assert_allclose(delta[reg.HIP_ROLL], dy / reg.LEG_LENGTH_M, rtol=1e-6)
    np.testing.assert_allclose(delta[reg.FOOT], -1.38 * dx / reg.LEG_LENGTH_M, rtol=1e-6)
    assert delta[reg.HIP_YAW] == 0.0 and delta[reg.KNEE] == 0.0
    assert delta[reg.HIP_PITCH] > 0 and delta[reg.HIP_ROLL] < 0
    # The blend scales the whole correction; the neutral point adds t_n * v.
    np.testing.assert_allclose(reg.foot_placement(kfp, err, 0.25), 0.25 * delta, rtol=1e-6)
    v = jnp.array([0.8, 0.1])
    with_neutral = np.asarray(reg.foot_placement(kfp, err, 1.0, v, 0.1))
    np.testing.assert_allclose(
        with_neutral[reg.HIP_PITCH], (dx + 0.1 * 0.8) / reg.LEG_LENGTH_M, rtol=1e-6
    )
    np.testing.assert_allclose(
        with_neutral[reg.HIP_ROLL], (dy + 0.1 * 0.1) / reg.LEG_LENGTH_M, rtol=1e-6
    )
    np.testing.assert_allclose(reg.foot_placement(jnp.zeros(2), err, 1.0), 0.0)


def test_torso_regulation_rights_the_pelvis():
    kt = jnp.array([0.8, 2.0])
    nose_down = np.asarray(reg.torso_regulation(kt, 0.0, 0.1, 0.0, 0.0))
    assert nose_down[reg.HIP_PITCH] < 0 and nose_down[reg.HIP_ROLL] == 0.0
    np.testing.assert_allclose(nose_down[reg.HIP_PITCH], -0.08, rtol=1e-6)
    left_up = np.asarray(reg.torso_regulation(kt, 0.05, 0.0, 0.0, 0.0))
    np.testing.assert_allclose(left_up[reg.HIP_ROLL], 0.1, rtol=1e-6)
    # Rates enter weighted by rate_gain_s.
    rates = np.asarray(reg.torso_regulation(kt, 0.0, 0.0, 1.0, 1.0, rate_gain_s=0.2))
    np.testing.assert_allclose(rates[[reg.HIP_PITCH, reg.HIP_ROLL]], [-0.16, 0.4], rtol=1e-6)


def test_heading_hold_and_tilt_compensation():
    np.testing.assert_allclose(reg.heading_hold(0.1)[reg.HIP_YAW], -0.1, rtol=1e-6)
    np.testing.assert_allclose(reg.heading_hold(-1.0, limit_rad=0.2)[reg.HIP_YAW], 0.2)
    assert float(jnp.sum(jnp.abs(reg.heading_hold(0.1)))) == pytest.approx(0.1)
    tilt = np.asarray(reg.swing_tilt_compensation(0.05, -0.1))
    np.testing.assert_allclose(tilt[[reg.HIP_PITCH, reg.HIP_ROLL]], [-0.1, -0.05], rtol=1e-6)
    assert tilt[reg.HIP_YAW] == tilt[reg.KNEE] == tilt[reg.FOOT] == 0.0


def test_pd_torque_is_saturated():
    limit = jnp.asarray(c.JOINT_TORQUE_LIMIT_NM, jnp.float32)
    kp, kd = jnp.full(10, 100.0), jnp.full(10, 2.0)
    q_t = jnp.linspace(-0.1, 0.1, 10)
    tau = reg.pd_torque(kp, kd, q_t, jnp.zeros(10), jnp.zeros(10), jnp.ones(10), limit)
    np.testing.assert_allclose(tau, 100.0 * q_t - 2.0, rtol=1e-5)
    far = reg.pd_torque(kp, kd, jnp.full(10, 10.0), jnp.zeros(10), jnp.zeros(10), 0.0, limit)
    np.testing.assert_allclose(far, limit)
    back = reg.pd_torque(kp, kd, jnp.full(10, -10.0), jnp.zeros(10), jnp.zeros(10), 0.0, limit)
    np.testing.assert_allclose(back, -limit)


def test_joint_signs_match_the_regulators_geometry():
    """+hip roll moves either foot to +y, +hip pitch moves it forward by about LEG_LENGTH_M
    per rad, +hip yaw turns it counter-clockwise (pelvis welded, from the home pose)."""
    from hzd_mjx.cassie.model import load_mj_model

    model = load_mj_model("mjx", fixed_base=True)
    data = mujoco.MjData(model)
    home = model.key(c.HOME_KEYFRAME).qpos.copy()
    motor_qpos = c.MOTOR_QPOS_IDX - 7  # the fixed base has no pelvis joints
    sites = [model.site(n).id for n in c.FOOT_SITES]

    def foot(q, leg):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        return data.site_xpos[sites[leg]].copy(), data.site_xmat[sites[leg]].reshape(3, 3).copy()

    h = 0.01
    for leg in (0, 1):
        p0, r0 = foot(home, leg)
        moved = {}
        for j in (reg.HIP_ROLL, reg.HIP_YAW, reg.HIP_PITCH):
            q = home.copy()
            q[motor_qpos[5 * leg + j]] += h
            p, r = foot(q, leg)
            turn = r @ r0.T
            moved[j] = ((p - p0) / h, np.arctan2(turn[1, 0], turn[0, 0]) / h)
        assert moved[reg.HIP_ROLL][0][1] > 0.5, leg
        np.testing.assert_allclose(moved[reg.HIP_PITCH][0][0], reg.LEG_LENGTH_M, rtol=0.05)
        assert moved[reg.HIP_YAW][1] == pytest.approx(1.0, abs=0.01), leg

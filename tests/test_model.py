"""The shipped Cassie models: structure, home pose, loop closure, MJX vs C MuJoCo."""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx

from hzd_mjx.cassie import constants as c
from hzd_mjx.cassie import physics
from hzd_mjx.cassie.model import ModelFileError, home_qpos, load_mj_model
from hzd_mjx.cassie.sensors import sole_heights

#: Largest `connect` violation (m) measured at home and in a PD hold (assets/cassie/README.md).
LOOP_ERROR_BOUND_M = 0.003


def _loop_error(data):
    eq = data.efc_pos[: data.nefc][
        data.efc_type[: data.nefc] == mujoco.mjtConstraint.mjCNSTR_EQUALITY
    ]
    return float(np.abs(eq).max())


@pytest.mark.parametrize("variant", ["mjx", "full"])
def test_models_load_with_expected_structure(variant):
    model = load_mj_model(variant)
    assert (model.nq, model.nv, model.nu, model.neq) == (c.NQ, c.NV, c.NU, 4)
    assert model.body_mass.sum() == pytest.approx(c.TOTAL_MASS_KG, abs=1e-3)
    names = [model.joint(i).name for i in range(model.njnt)]
    for name, qadr, vadr in zip(c.MOTOR_JOINTS, c.MOTOR_QPOS_IDX, c.MOTOR_QVEL_IDX, strict=True):
        j = names.index(name)
        assert model.jnt_qposadr[j] == qadr and model.jnt_dofadr[j] == vadr, name
    springs = [f"{leg}-{j}" for leg in c.LEGS for j in ("shin", "heel-spring")]
    np.testing.assert_array_equal(
        [model.jnt_qposadr[names.index(n)] for n in springs], c.SPRING_QPOS_IDX
    )
    assert all(model.jnt_stiffness[names.index(n)] > 0 for n in springs)
    ball = int(np.flatnonzero(model.jnt_type == mujoco.mjtJoint.mjJNT_BALL)[0])
    assert model.jnt_qposadr[ball] == c.PELVIS_QUAT_QPOS.start
    assert model.jnt_dofadr[ball] == c.PELVIS_ANGVEL_QVEL.start
    np.testing.assert_allclose(model.actuator_gear[:, 0], c.MOTOR_GEAR)
    np.testing.assert_allclose(model.actuator_ctrlrange[:, 1], c.MOTOR_CTRL_LIMIT)
    for leg, i in (("left", 0), ("right", 5)):
        rng = model.jnt_range[[names.index(f"{leg}-{j}") for j in c.LEG_MOTOR_JOINTS]]
        expected = c.LEFT_MOTOR_RANGE_RAD * (c.MIRROR_SIGN[:, None] if i else 1.0)
        np.testing.assert_allclose(np.sort(rng, axis=1), np.sort(expected, axis=1), atol=1e-3)


def test_mjx_model_is_feet_only_newton(mj_model):
    assert mj_model.opt.solver == mujoco.mjtSolver.mjSOL_NEWTON
    colliding = [mj_model.geom(i).name for i in range(mj_model.ngeom) if mj_model.geom_contype[i]]
    assert sorted(colliding) == sorted(c.FOOT_GEOMS)
    assert mj_model.nmesh == 0
    mjx.put_model(mj_model)  # MJX accepts it (PGS would raise NotImplementedError)


@pytest.mark.parametrize("variant", ["mjx", "full"])
def test_home_keyframe_stands_with_closed_loops(variant):
    model = load_mj_model(variant)
    data = mujoco.MjData(model)
    data.qpos[:] = home_qpos(model)
    mujoco.mj_forward(model, data)
    assert _loop_error(data) < LOOP_ERROR_BOUND_M
    soles = sole_heights(data.site_xpos[[model.site(n).id for n in c.SOLE_SITES], 2])
    np.testing.assert_allclose(np.asarray(soles), 0.0, atol=0.002)
    q = data.qpos[c.MOTOR_QPOS_IDX]
    lo, hi = model.jnt_range[[model.joint(n).id for n in c.MOTOR_JOINTS]].T
    assert np.all((q > lo) & (q < hi))


def test_fixed_base_pd_hold_keeps_joints_and_loops(mj_model):
    model = load_mj_model("mjx", fixed_base=True)
    assert (model.nq, model.nv) == (c.NQ - 7, c.NV - 6)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    qadr, vadr = c.MOTOR_QPOS_IDX - 7, c.MOTOR_QVEL_IDX - 6
    target = data.qpos[qadr].copy()
    kp, kd = np.array([200.0, 200, 200, 200, 50] * 2), np.array([10.0, 10, 10, 10, 2] * 2)
    worst_joint = worst_loop = 0.0
    for _ in range(int(1.0 / model.opt.timestep)):
        tau = kp * (target - data.qpos[qadr]) - kd * data.qvel[vadr]
        data.ctrl[:] = np.clip(tau / c.MOTOR_GEAR, -c.MOTOR_CTRL_LIMIT, c.MOTOR_CTRL_LIMIT)
        mujoco.mj_step(model, data)
        worst_joint = max(worst_joint, np.abs(data.qpos[qadr] - target).max())
        worst_loop = max(worst_loop, _loop_error(data))
    assert worst_joint < 0.05
    assert worst_loop < LOOP_ERROR_BOUND_M


def test_mjx_matches_c_mujoco_on_short_rollout(mj_model):
    """Same model, same open-loop torques, 0.1 s standing: qpos agree to float32 accuracy.
    It steps with `physics.step`, the MJX step every compiled program of the package calls,
    traced once: another program reuses that trace instead of tracing MJX again."""
    n = 50
    t = np.arange(n)[:, None] * mj_model.opt.timestep
    ctrl = 0.2 * c.MOTOR_CTRL_LIMIT * np.sin(2 * np.pi * np.linspace(1, 3, c.NU) * t)
    data = mujoco.MjData(mj_model)
    mujoco.mj_resetDataKeyframe(mj_model, data, 0)
    dx = mjx.put_data(mj_model, data)
    ref = []
    for u in ctrl:
        data.ctrl[:] = u
        mujoco.mj_step(mj_model, data)
        ref.append(data.qpos.copy())
    mx = mjx.put_model(mj_model)

    @jax.jit
    def rollout(dx, ctrl):
        def body(d, u):
            d = physics.step(mx, d.replace(ctrl=u))
            return d, d.qpos

        return jax.lax.scan(body, dx, ctrl)[1]

    out = np.asarray(rollout(dx, jnp.asarray(ctrl, jnp.float32)))
    err = np.abs(out - np.array(ref)).max()
    assert err < 2e-3, err

    def inner(closed):
        return next(e.params["jaxpr"] for e in closed.eqns if "jit" in e.primitive.name)

    first = jax.make_jaxpr(lambda d: physics.step(mx, d))(dx)
    other = jax.make_jaxpr(lambda d: 2.0 * physics.step(mx, d).qpos)(dx)
    assert inner(first) is inner(other)


def test_missing_model_file_names_the_path(tmp_path):
    missing = tmp_path / "nope.xml"
    with pytest.raises(ModelFileError, match="nope.xml"):
        load_mj_model(path=missing)


def test_wrong_model_file_is_rejected(tmp_path):
    bad = tmp_path / "box.xml"
    bad.write_text(
        "<mujoco><worldbody><body><freejoint/><geom size='0.1'/></body></worldbody></mujoco>"
    )
    with pytest.raises(ModelFileError, match="not the expected Cassie model"):
        load_mj_model(path=bad)
    with pytest.raises(ValueError, match="unknown model variant"):
        load_mj_model("bogus")

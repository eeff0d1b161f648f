"""The numbers of `test_turning.test_yaw_rate_off_reproduces_the_shipped_policy`: the
shipped policy's controller torques, env ticks and full-model tracking numbers, computed by
whatever `hzd_mjx` is imported, under the XLA settings of the process.

The test computes them with the code of today; its references were made by this file run
against the code before the yaw-rate command (commit 0497120), with this repository's
environment:

    git worktree add /tmp/before-turning 0497120
    PYTHONPATH=/tmp/before-turning python tests/turning_off_reference.py OUT.npz

With JAX's defaults this gives `data/turning_off_reference.npz`; with the tests' settings
(`JAX_DISABLE_MOST_OPTIMIZATIONS=1 XLA_FLAGS=--xla_cpu_use_fusion_emitters=false`, see
`conftest.py`) `data/turning_off_reference_fast_xla.npz`. Both were made on a 2-core AMD
EPYC CPU.
"""

import os
import sys
from pathlib import Path

os.environ.setdefault("JAX_PLATFORMS", "cpu")

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from hzd_mjx import policy as pol  # noqa: E402
from hzd_mjx.evaluation import Protocol, load_inputs, make_engine, run_tracking  # noqa: E402
from hzd_mjx.hzd import controller as hzd  # noqa: E402

SHIPPED = Path(__file__).resolve().parents[1] / "experiments" / "paper_h200_tracking_23min"
#: The tests' `env` fixture.
ENV_OVERRIDES = {"command.resample_times_s": (2.5,)}


def lateral_obs(command):
    """A perturbed mid-stance observation under `command` (vx, vy[, yaw_rate]): nonzero
    lateral velocity, roll, yaw and rates (the walking-controller tests use it too)."""
    ks = jax.random.split(jax.random.PRNGKey(2), 4)
    q = jnp.asarray(hzd.nominal_alpha()[:, 0])
    return hzd.HZDObservation(
        joint_pos=hzd.legs_from_roles(q, hzd.LEFT) + 0.05 * jax.random.normal(ks[0], (10,)),
        joint_vel=jax.random.normal(ks[1], (10,)),
        rpy=jnp.array([0.08, -0.05, 0.12]),
        rpy_rate=0.5 * jax.random.normal(ks[2], (3,)),
        velocity=jnp.array([0.4, 0.25]),
        foot_height=jnp.array([0.0, 0.05]),
        command=jnp.asarray(command, jnp.float32),
    )


def compute(shipped, env, env_step):
    """-> (the reference's arrays by name, the tracking commands, the tracking rows) of the
    shipped policy `shipped` on `env` (`ENV_OVERRIDES`), stepped by `env_step` (its jitted
    ``env.step``)."""
    out = {}
    # the walking controller, substep by substep, through a command step at substep 15
    init_fn, step_fn = shipped.controller(0.002)
    step = jax.jit(step_fn)
    obs = lateral_obs(jnp.zeros(2))
    state, taus = init_fn(obs), []
    for i in range(60):
        cmd = jnp.array([1.0, -0.3]) if i >= 15 else obs.command
        tau, state = step(shipped.params, state, obs.replace(command=cmd))
        taus.append(np.asarray(tau))
    out["torques"] = np.stack(taus)
    # the env under the shipped policy
    spec, _ = pol.make_policy_spec(env, jax.random.PRNGKey(0))
    s = jax.jit(env.reset_with_command)(jax.random.PRNGKey(2), jnp.array([0.5, 0.0]))
    rewards, obss = [], []
    for _ in range(25):
        s = env_step(s, spec.apply(shipped.params, s.obs))
        rewards.append(float(s.reward))
        obss.append(np.asarray(s.obs))
    out["env_rewards"] = np.asarray(rewards)
    out["env_obs"] = np.stack(obss)
    out["env_qpos"] = np.asarray(s.pipeline_state.qpos)
    # the evaluation's tracking numbers in the full model
    proto = Protocol(
        tracking_seconds=2.0, steady_state_from_s=1.0, tracking_vx=(0.5,), tracking_vy=(0.0, 0.3)
    )
    cmds, rec, rows = run_tracking(make_engine("mujoco_full", shipped).batch, proto, 0.02)
    out["full_abs_error"] = np.asarray([r["abs_error_mps"] for r in rows])
    out["full_mean_error"] = np.asarray([r["mean_velocity_error_mps"] for r in rows])
    out["full_velocity_filtered"] = np.asarray(rec["velocity_filtered"])
    return out, cmds, rows


def main(out_path: str) -> None:
    from hzd_mjx.cassie.env import make_env

    env = make_env(ENV_OVERRIDES)
    out, _, _ = compute(load_inputs(SHIPPED).policy, env, jax.jit(env.step))
    np.savez(out_path, **out)


if __name__ == "__main__":
    main(sys.argv[1])

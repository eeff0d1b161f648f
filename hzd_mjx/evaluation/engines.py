"""Two simulators that walk a policy through given commands and forces, per control tick.

Both step the same jitted policy + HZD controller (`hzd_mjx.walking_controller`) every
physics step and record the same per-tick quantities (:func:`record`):

* `MJXEngine`: the MJX training model (feet-only contacts, 2 ms), whole batches of
  episodes in one jitted `vmap(scan)`;
* `CMujocoEngine`: C MuJoCo on the full-fidelity model (every link collision, PGS,
  0.5 ms), one episode at a time, stopped at the first fall (sim-to-sim).

An engine's ``batch(commands [B, T, 2] m/s, forces [B, T, 3] N, delays_ms = 0) ->
records`` holds ``{name: [B, T, ...]}`` numpy arrays; a force is applied at the pelvis for
the whole tick. ``delays_ms`` delays what the walking controller reads (the
HZDObservation; policy and controller inputs both, the command excepted: it is what the
user sends) by that many milliseconds, quantised to the engine's physics step
(`delay_steps`), through a `cassie.delay` line pushed every physics step: [B] delays the
whole observation, [B, 2] the joint encoders and the pelvis state by their own delays
(`cassie.perception.JOINT_FIELDS`, `PELVIS_FIELDS`). The records hold the true, undelayed
state. Delay 0 is the identity (a one-slot line), so it reproduces the undelayed engines.
The engines run the policy's controller as its env config sets it up, command shaping
(``command.max_accel_mps2``) included; `reshaped` gives the same engine with other shaping.

Commands may be (vx, vy) or (vx, vy, yaw_rate) (rad/s); each is fitted to the policy's task
(`commands.fit_command`: a planar command to a task that turns means yaw rate 0), so the
protocols may give (vx, vy) to any policy.
"""

from __future__ import annotations

import copy
from pathlib import Path

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from hzd_mjx import policy as pol
from hzd_mjx.cassie import commands, physics, sensors
from hzd_mjx.cassie import constants as c
from hzd_mjx.cassie.delay import delay_init, delay_push
from hzd_mjx.cassie.env import CassieWalk
from hzd_mjx.cassie.model import load_mj_model
from hzd_mjx.cassie.perception import read_by_source
from hzd_mjx.cassie.termination import fell
from hzd_mjx.es.rollout import chunked_vmap, cpu_chunk_size
from hzd_mjx.walking_controller import make_walking_controller

ENGINES = ("mjx", "mujoco_full")


class EvalPolicy:
    """A policy to evaluate: the run's env (its config) and flat parameters [D]."""

    def __init__(self, env: CassieWalk, params: np.ndarray | None = None):
        self.env = env
        self.spec, theta0 = pol.make_policy_spec(env, jax.random.PRNGKey(0))
        if params is None:
            params = np.zeros_like(np.asarray(theta0))  # all-zero network: output 0.5 = nominal
        if np.shape(params) != theta0.shape:
            raise ValueError(
                f"policy has {np.shape(params)} parameters, expected ({theta0.shape[0]},)"
            )
        self.params = jnp.asarray(params, jnp.float32)

    def controller(self, dt_s: float):
        """The walking controller ``(init_fn, step_fn)`` for a physics step of `dt_s`."""
        return make_walking_controller(
            dt_s=dt_s,
            tick_substeps=int(round(self.env.dt / dt_s)),
            controller_config=self.env.config.controller,
            output_scaling=self.env.output_scaling,
            unravel=self.spec.unravel,
            mirror_observation=bool(self.env.config.policy.mirror_observation),
            max_accel_mps2=self.env.config.command.max_accel_mps2,
            turning_inputs=bool(self.env.config.policy.turning_inputs),
        )


def sole_site_ids(mj_model: mujoco.MjModel) -> np.ndarray:
    """Site ids [4] of the left toe, left heel, right toe, right heel."""
    return np.array([mj_model.site(n).id for n in c.SOLE_SITES])


def delay_steps(delays_ms, timestep_s: float, batch: int) -> np.ndarray:
    """Delays (ms; None: all 0) -> whole physics steps [B, 2] int32 (rounded, half up) of
    the joint encoders and the pelvis state: a scalar or [B] delays both, [B, 2] each."""
    if delays_ms is None:
        return np.zeros((batch, 2), np.int32)
    ms = np.asarray(delays_ms, np.float64)
    ms = ms if ms.ndim == 2 else np.broadcast_to(ms, (batch,))[:, None]
    ms = np.broadcast_to(ms, (batch, 2))
    if np.any(ms < 0) or not np.all(np.isfinite(ms)):
        raise ValueError(f"observation delays must be finite and >= 0 ms, got {ms.tolist()}")
    # 1e-9: a half step must round up although 1e3 * 0.002 is a hair above 2 in floats
    return np.floor(ms / (1e3 * timestep_s) + 0.5 + 1e-9).astype(np.int32)


def delayed(line, obs, steps):
    """Push the newest observation into the line; (the joint fields `steps[0]` and the
    pelvis fields `steps[1]` physics steps old with the newest command, the line)."""
    line = delay_push(line, obs)
    return read_by_source(line, steps).replace(command=obs.command), line


def reshaped(engine, max_accel_mps2):
    """An engine of the same kind as `engine` whose policy's controller shapes the command
    at `max_accel_mps2` (per axis, m/s²; all 0: unshaped) instead of as its env config
    says. Raises ValueError where the policy's task does not shape commands."""
    rates = commands.check_max_accel(max_accel_mps2)
    policy = engine.policy
    cfg = policy.env.config.copy_and_resolve_references()
    cfg.command.max_accel_mps2 = rates
    other = copy.copy(policy)
    other.env = type(policy.env)(cfg)  # validates the config (the joystick task refuses)
    if isinstance(engine, MJXEngine):
        return MJXEngine(other)
    return CMujocoEngine(other, engine.variant)


def record(obs, hstate, qpos, fallen) -> dict:
    """What an engine keeps of one control tick (SI units, heading frame velocities; the
    pelvis position in the world, the yaw-rate step average and heading target 0 unless
    the policy turns)."""
    return {
        "velocity": obs.velocity,
        "velocity_filtered": hstate.velocity_filtered,
        "step_velocity": hstate.step_velocity,
        "step_yaw_rate": hstate.step_yaw_rate,
        "heading_target": hstate.heading_target,
        "num_steps": hstate.num_steps,
        "stance": hstate.stance,
        "phase": hstate.phase,
        "joint_pos": obs.joint_pos,
        "joint_vel": obs.joint_vel,
        "rpy": obs.rpy,
        "position": qpos[:2],
        "height": qpos[2],
        "fallen": fallen,
    }


def fit_commands(policy, commands_: np.ndarray) -> np.ndarray:
    """Commands [..., 2 or 3] as the policy's task takes them (`commands.fit_command`)."""
    return commands.fit_command(np.asarray(commands_, np.float32), policy.env.command_size)


class MJXEngine:
    """Batched MJX episodes from the home keyframe, jitted once per batch size."""

    def __init__(self, policy: EvalPolicy):
        self.policy = policy
        self._compiled = {}

    @property
    def timestep_s(self) -> float:
        """The physics step (s): the quantum of an observation delay."""
        return float(self.policy.env.mj_model.opt.timestep)

    def batch(self, commands: np.ndarray, forces: np.ndarray, delays_ms=None) -> dict:
        """commands [B, T, 2 or 3] and forces [B, T, 3] per control tick, observation
        delays [B] or [B, 2] (ms, default 0; `delay_steps`) -> records [B, T, ...].
        Compiled once per batch shape and longest delay."""
        commands = fit_commands(self.policy, commands)
        batch = commands.shape[0]
        steps = delay_steps(delays_ms, self.timestep_s, batch)
        chunk = cpu_chunk_size(batch)
        padded = -(-batch // chunk) * chunk if chunk else batch
        if padded != batch:  # repeat the last episode to fill the last chunk
            commands = np.concatenate([commands, np.repeat(commands[-1:], padded - batch, 0)])
            forces = np.concatenate([forces, np.repeat(forces[-1:], padded - batch, 0)])
            steps = np.concatenate([steps, np.repeat(steps[-1:], padded - batch, 0)])
        key = (chunk, padded, int(steps.max()))
        if key not in self._compiled:
            fn = chunked_vmap(self._episode_fn(key[2]), chunk, padded)
            self._compiled[key] = jax.jit(fn)
        out = self._compiled[key](jnp.asarray(commands), jnp.asarray(forces), jnp.asarray(steps))
        return jax.tree.map(lambda x: np.asarray(x)[:batch], out)

    def _episode_fn(self, max_steps: int):
        env, params = self.policy.env, self.policy.params
        model, observe, n_sub = env.sys, env.hzd_observation, env.n_substeps
        init_fn, step_fn = self.policy.controller(float(env.mj_model.opt.timestep))
        pelvis, gear, term = env.pelvis_body_id, env.motor_gear, env.config.termination
        home = jnp.asarray(env.mj_model.key(c.HOME_KEYFRAME).qpos, jnp.float32)

        def episode(cmds, frcs, steps):
            def tick(carry, inp):
                data, cs, line, down = carry
                cmd, force = inp

                def substep(carry, _):
                    data, cs, line = carry
                    obs, line = delayed(line, observe(data, cmd), steps)
                    tau, cs = step_fn(params, cs, obs)
                    xfrc = data.xfrc_applied.at[pelvis, :3].set(force)
                    data = physics.step(model, data.replace(ctrl=tau / gear, xfrc_applied=xfrc))
                    return (data, cs, line), None

                (data, cs, line), _ = jax.lax.scan(substep, (data, cs, line), None, n_sub)
                o = observe(data, cmd)
                down = down | fell(data.qpos, o.rpy, term) | ~jnp.all(jnp.isfinite(data.qpos))
                return (data, cs, line, down), record(o, cs.hzd, data.qpos, down)

            data = physics.forward(model, mjx.make_data(model).replace(qpos=home))
            obs0 = observe(data, cmds[0])
            carry = (data, init_fn(obs0), delay_init(obs0, max_steps), jnp.zeros((), bool))
            _, recs = jax.lax.scan(tick, carry, (cmds, frcs))
            return recs

        return episode


class CMujocoEngine:
    """C MuJoCo on the full-fidelity model with the jitted policy + controller."""

    def __init__(self, policy: EvalPolicy, variant: str = "full"):
        self.policy, self.variant = policy, variant
        self.model = load_mj_model(variant)
        dt = float(self.model.opt.timestep)
        self.n_sub = int(round(policy.env.dt / dt))
        init_fn, step_fn = policy.controller(dt)
        self.sole = sole_site_ids(self.model)
        self.pelvis = self.model.body(c.PELVIS_BODY).id
        term, params = policy.env.config.termination, policy.params
        gear = jnp.asarray(c.MOTOR_GEAR)

        @jax.jit
        def control(cs, line, steps, qpos, qvel, z, cmd):
            obs, line = delayed(line, sensors.hzd_observation(qpos, qvel, z, cmd), steps)
            tau, cs = step_fn(params, cs, obs)
            return tau / gear, cs, line

        @jax.jit
        def observe(cs, qpos, qvel, z, cmd):
            o = sensors.hzd_observation(qpos, qvel, z, cmd)
            return record(o, cs.hzd, qpos, fell(qpos, o.rpy, term))

        self._control, self._observe = control, observe
        self._init = jax.jit(
            lambda qpos, qvel, z, cmd: init_fn(sensors.hzd_observation(qpos, qvel, z, cmd))
        )

    @property
    def timestep_s(self) -> float:
        """The physics step (s): the quantum of an observation delay."""
        return float(self.model.opt.timestep)

    def episode(self, commands: np.ndarray, forces: np.ndarray, frames=None, delay_ms=0.0) -> dict:
        """commands [T, 2 or 3], forces [T, 3] per control tick, an observation delay (ms; a
        pair: joint encoders, pelvis state) -> records [T, ...]; stops early after a fall
        (the rest padded with the fallen record). `frames(model, data)` is called after
        every tick."""
        commands = fit_commands(self.policy, commands)
        m, d = self.model, mujoco.MjData(self.model)
        mujoco.mj_resetDataKeyframe(m, d, 0)
        mujoco.mj_forward(m, d)
        pair = np.broadcast_to(np.asarray(delay_ms, np.float64), (2,))
        steps = delay_steps(pair[None], self.timestep_s, 1)[0]
        z = d.site_xpos[self.sole, 2]
        cs = self._init(d.qpos, d.qvel, z, commands[0])
        obs0 = sensors.hzd_observation(d.qpos, d.qvel, z, commands[0])
        line = delay_init(obs0, int(steps.max()))
        steps = jnp.asarray(steps, jnp.int32)
        recs, down = [], False
        for t in range(len(commands)):
            cmd = commands[t].astype(np.float32)
            d.xfrc_applied[self.pelvis, :3] = forces[t]
            for _ in range(self.n_sub):
                z = d.site_xpos[self.sole, 2]
                ctrl, cs, line = self._control(cs, line, steps, d.qpos, d.qvel, z, cmd)
                d.ctrl[:] = np.asarray(ctrl)
                mujoco.mj_step(m, d)
            rec = jax.device_get(self._observe(cs, d.qpos, d.qvel, d.site_xpos[self.sole, 2], cmd))
            down = down or bool(rec["fallen"]) or not np.all(np.isfinite(d.qpos))
            rec["fallen"] = down
            recs.append(rec)
            if frames is not None:
                frames(m, d)
            if down:
                recs += [rec] * (len(commands) - t - 1)
                break
        return {k: np.stack([r[k] for r in recs]) for k in recs[0]}

    def batch(self, commands: np.ndarray, forces: np.ndarray, delays_ms=None) -> dict:
        """`episode` for each of B episodes, one at a time -> records [B, T, ...];
        `delays_ms` as `MJXEngine.batch`."""
        ms = delay_steps(delays_ms, self.timestep_s, len(commands)) * 1e3 * self.timestep_s
        outs = [
            self.episode(cm, fo, delay_ms=dl)
            for cm, fo, dl in zip(commands, forces, ms, strict=True)
        ]
        return {k: np.stack([o[k] for o in outs]) for k in outs[0]}


def make_engine(name: str, policy: EvalPolicy):
    """The engine called `name` (one of `ENGINES`) for `policy`."""
    if name == "mjx":
        return MJXEngine(policy)
    if name == "mujoco_full":
        return CMujocoEngine(policy)
    raise ValueError(f"unknown engine {name!r}; valid: {list(ENGINES)}")


def render_video(policy: EvalPolicy, out_dir: Path, seconds: float = 6.0) -> str:
    """Render the full model walking at 0.5 m/s with the offscreen renderer; returns the
    path of walk.mp4 (walk.gif where imageio has no ffmpeg backend)."""
    import imageio

    sim = CMujocoEngine(policy)
    dt = policy.env.dt
    frames = []
    renderer = mujoco.Renderer(sim.model, 240, 320)
    every = max(1, int(round((1 / 30) / dt)))
    counter = {"i": 0}

    def grab(m, d):
        if counter["i"] % every == 0:
            renderer.update_scene(d, camera="track")
            frames.append(renderer.render())
        counter["i"] += 1

    ticks = int(round(seconds / dt))
    sim.episode(np.tile(np.float32([0.5, 0.0]), (ticks, 1)), np.zeros((ticks, 3)), frames=grab)
    renderer.close()
    path = Path(out_dir) / "walk.mp4"
    try:
        imageio.mimsave(path, frames, fps=1.0 / (every * dt))
    except Exception:  # noqa: BLE001 - no ffmpeg backend: fall back to GIF
        path.unlink(missing_ok=True)
        path = Path(out_dir) / "walk.gif"
        imageio.mimsave(path, frames[::2], duration=2 * every * dt, loop=0)
    return str(path)

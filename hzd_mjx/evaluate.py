"""Evaluate a trained policy: the paper's three results, in MJX and in C MuJoCo (sim-to-sim).

    python -m hzd_mjx.evaluate RUN_DIR [--engines mjx mujoco_full] [--quick] [--video]
    python -m hzd_mjx.evaluate --nominal OUT_DIR      # the untrained nominal gait

RUN_DIR holds `params.npz` and `config.json` (a training run or `experiments/<name>/`).
Engines: `mjx` is the MJX training model (feet-only contacts, 2 ms), stepped batched;
`mujoco_full` is C MuJoCo on the full-fidelity model (every link collision, PGS, 0.5 ms),
with the same jitted policy + controller (`walking_controller`) called every 0.5 ms.

Protocols (durations in `Protocol`):
1. speed tracking (paper Fig. 3): one 20 s episode per constant command on a grid over
   vx ∈ [-0.5, 1.0], vy ∈ [-0.3, 0.3] m/s; the error of a command is the mean absolute
   difference between the step-averaged pelvis velocity (the mean over each walking step,
   which removes the natural within-step sway) and the command over the last 10 s, per
   axis (`tracking_abs_error_max_mps`, the acceptance measure); beside it the error of the
   mean velocity over those 10 s (`tracking_mean_velocity_error_max_mps`: drift only, the
   step-to-step sway averages out); plus one episode through a schedule of changing
   commands, plotted.
2. limit cycle (Fig. 4): 20 s at vx = 0.5 m/s; phase portraits q vs q̇ of the left and right
   hip roll, hip pitch and knee over the last 10 s. Convergence: RMS spread of the joint
   state at successive left-stance starts; symmetry: mean |left-stance step − mirrored
   right-stance step| of the joint trajectories resampled on the phase (rad).
3. push robustness (Fig. 5): walk at vx = 0.5 m/s, a constant horizontal force at the
   pelvis for 0.5 s starting at t = 4 s, then walk to t = 10 s; a push is survived if the
   robot does not fall. The magnitude is swept in 5 N steps forward, backward and
   sideways (+y); the result is the largest magnitude survived below the first failure.
   The velocity response to a 25 N backward push at vx = 0.8 m/s is plotted.
Writes RUN_DIR/evaluation.json and PNG plots (and walk.mp4 / walk.gif with --video).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from hzd_mjx.cassie import constants as c
from hzd_mjx.cassie import sensors
from hzd_mjx.cassie.env import CassieWalk, default_config
from hzd_mjx.cassie.model import load_mj_model
from hzd_mjx.checkpoint import load_params_portable
from hzd_mjx.es import train as es_train
from hzd_mjx.lineage import params_provenance
from hzd_mjx.plots import plot_limit_cycle, plot_push, plot_tracking
from hzd_mjx.walking_controller import make_walking_controller

ENGINES = ("mjx", "mujoco_full")


@dataclasses.dataclass(frozen=True)
class Protocol:
    tracking_seconds: float = 20.0
    steady_state_from_s: float = 10.0
    tracking_vx: tuple = (-0.5, -0.25, 0.0, 0.25, 0.5, 0.75, 1.0)
    tracking_vy: tuple = (-0.3, 0.0, 0.3)
    schedule: tuple = (
        (0.0, 0.0),
        (0.5, 0.0),
        (1.0, 0.0),
        (0.5, 0.3),
        (0.0, 0.0),
        (-0.5, 0.0),
        (0.3, -0.3),
        (0.0, 0.0),
    )
    schedule_segment_s: float = 5.0
    limit_cycle_vx: float = 0.5
    push_walk_vx: float = 0.5
    push_start_s: float = 4.0
    push_duration_s: float = 0.5
    push_episode_s: float = 10.0
    push_magnitudes_N: tuple = tuple(range(0, 205, 5))
    response_vx: float = 0.8
    response_force_N: float = 25.0


QUICK = Protocol(
    tracking_seconds=6.0,
    steady_state_from_s=3.0,
    tracking_vx=(0.0, 0.5),
    tracking_vy=(0.0,),
    schedule=((0.0, 0.0), (0.5, 0.0)),
    schedule_segment_s=2.0,
    push_start_s=2.0,
    push_episode_s=4.0,
    push_magnitudes_N=(0, 20, 40),
)


# ----------------------------------------------------------------------------- engines
class _Policy:
    """Loaded parameters + the run's env config."""

    def __init__(self, run_dir: Path | None, params: np.ndarray | None = None):
        cfg = default_config()
        if run_dir is not None and (run_dir / "config.json").is_file():
            from hzd_mjx.train import load_run_config

            cfg = load_run_config(run_dir).env
        self.env = CassieWalk(cfg)
        self.spec, theta0 = es_train.make_policy_spec(self.env, jax.random.PRNGKey(0))
        if params is None:
            params = np.zeros_like(np.asarray(theta0))  # all-zero network: output 0.5 = nominal
        if params.shape != theta0.shape:
            raise ValueError(f"policy has {params.shape[0]} parameters, expected {theta0.shape[0]}")
        self.params = jnp.asarray(params, jnp.float32)

    def controller(self, dt_s: float):
        tick = int(round(self.env.dt / dt_s))
        return make_walking_controller(
            dt_s=dt_s,
            tick_substeps=tick,
            controller_config=self.env.config.controller,
            output_scaling=self.env.output_scaling,
            unravel=self.spec.unravel,
            mirror_observation=bool(self.env.config.policy.mirror_observation),
        )


def _fell(qpos, rpy, term) -> bool:
    return (
        (qpos[2] < term.min_height_m)
        | (qpos[2] > term.max_height_m)
        | (jnp.maximum(jnp.abs(rpy[0]), jnp.abs(rpy[1])) > term.max_tilt_rad)
    )


def run_mjx(policy: _Policy, commands: np.ndarray, forces: np.ndarray) -> dict:
    """Batched MJX episodes. commands [B, T, 2] and forces [B, T, 3] per control tick."""
    batch = commands.shape[0]
    # On CPU, batches above 48 deadlock XLA's batched Cholesky (see hzd_mjx.es.train):
    # pad to a multiple of 32 and evaluate as a lax.map over chunks of 32.
    chunk = 32 if jax.default_backend() == "cpu" and batch > 32 else 0
    padded = -(-batch // chunk) * chunk if chunk else batch
    if padded != batch:
        pad = padded - batch
        commands = np.concatenate([commands, np.repeat(commands[-1:], pad, 0)])
        forces = np.concatenate([forces, np.repeat(forces[-1:], pad, 0)])
    cache = policy.__dict__.setdefault("_mjx_batch", {})
    if (chunk, padded) not in cache:
        cache[(chunk, padded)] = jax.jit(es_train._batched(_mjx_episode_fn(policy), chunk, padded))
    out = cache[(chunk, padded)](jnp.asarray(commands), jnp.asarray(forces))
    return jax.tree.map(lambda x: np.asarray(x)[:batch], out)


def _mjx_episode_fn(policy: _Policy):
    env = policy.env
    model = env.mjx_model
    init_fn, step_fn = policy.controller(float(env.mj_model.opt.timestep))
    sole, pelvis, n_sub = env._sole_ids, env._pelvis_id, env.n_substeps
    term = env.config.termination
    home = jnp.asarray(env.mj_model.key(c.HOME_KEYFRAME).qpos, jnp.float32)

    def episode(cmds, frcs):
        data = mjx.make_data(model)
        data = mjx.forward(model, data.replace(qpos=home))
        obs = sensors.hzd_observation(data.qpos, data.qvel, data.site_xpos[sole, 2], cmds[0])
        cs = init_fn(obs)

        def tick(carry, inp):
            data, cs, fallen = carry
            cmd, force = inp

            def sub(carry, _):
                data, cs = carry
                o = sensors.hzd_observation(data.qpos, data.qvel, data.site_xpos[sole, 2], cmd)
                tau, cs = step_fn(policy.params, cs, o)
                xfrc = data.xfrc_applied.at[pelvis, :3].set(force)
                data = mjx.step(model, data.replace(ctrl=tau / env._gear, xfrc_applied=xfrc))
                return (data, cs), None

            (data, cs), _ = jax.lax.scan(sub, (data, cs), None, n_sub)
            o = sensors.hzd_observation(data.qpos, data.qvel, data.site_xpos[sole, 2], cmd)
            fallen = fallen | _fell(data.qpos, o.rpy, term) | ~jnp.all(jnp.isfinite(data.qpos))
            rec = _record(o, cs.hzd, data.qpos[2], fallen)
            return (data, cs, fallen), rec

        _, recs = jax.lax.scan(tick, (data, cs, jnp.zeros((), bool)), (cmds, frcs))
        return recs

    return episode


def _record(obs, hstate, height, fallen) -> dict:
    return {
        "velocity": obs.velocity,
        "velocity_filtered": hstate.velocity_filtered,
        "step_velocity": hstate.step_velocity,
        "num_steps": hstate.num_steps,
        "stance": hstate.stance,
        "phase": hstate.phase,
        "joint_pos": obs.joint_pos,
        "joint_vel": obs.joint_vel,
        "rpy": obs.rpy,
        "height": height,
        "fallen": fallen,
    }


class _CMujoco:
    """C MuJoCo on the full-fidelity model with the jitted policy + controller."""

    def __init__(self, policy: _Policy, variant: str = "full"):
        self.policy = policy
        self.model = load_mj_model(variant)
        dt = float(self.model.opt.timestep)
        self.n_sub = int(round(policy.env.dt / dt))
        init_fn, step_fn = policy.controller(dt)
        self.sole = np.array([self.model.site(n).id for n in c.SOLE_SITES])
        self.pelvis = self.model.body(c.PELVIS_BODY).id
        self.term = policy.env.config.termination
        params = policy.params

        @jax.jit
        def control(cs, qpos, qvel, z, cmd):
            o = sensors.hzd_observation(qpos, qvel, z, cmd)
            tau, cs = step_fn(params, cs, o)
            return tau / jnp.asarray(c.MOTOR_GEAR), cs

        @jax.jit
        def observe(cs, qpos, qvel, z, cmd):
            o = sensors.hzd_observation(qpos, qvel, z, cmd)
            fallen = _fell(qpos, o.rpy, policy.env.config.termination)
            return _record(o, cs.hzd, qpos[2], fallen)

        self._control, self._observe = control, observe
        self._init = jax.jit(
            lambda qpos, qvel, z, cmd: init_fn(sensors.hzd_observation(qpos, qvel, z, cmd))
        )

    def episode(self, commands: np.ndarray, forces: np.ndarray, frames=None) -> dict:
        """commands [T, 2], forces [T, 3] per control tick; stops early after a fall."""
        m, d = self.model, mujoco.MjData(self.model)
        mujoco.mj_resetDataKeyframe(m, d, 0)
        mujoco.mj_forward(m, d)
        cs = self._init(d.qpos, d.qvel, d.site_xpos[self.sole, 2], commands[0])
        recs, fallen = [], False
        for t in range(len(commands)):
            cmd = commands[t].astype(np.float32)
            d.xfrc_applied[self.pelvis, :3] = forces[t]
            for _ in range(self.n_sub):
                ctrl, cs = self._control(cs, d.qpos, d.qvel, d.site_xpos[self.sole, 2], cmd)
                d.ctrl[:] = np.asarray(ctrl)
                mujoco.mj_step(m, d)
            rec = jax.device_get(self._observe(cs, d.qpos, d.qvel, d.site_xpos[self.sole, 2], cmd))
            fallen = fallen or bool(rec["fallen"]) or not np.all(np.isfinite(d.qpos))
            rec["fallen"] = fallen
            recs.append(rec)
            if frames is not None:
                frames(m, d)
            if fallen:  # pad the rest of the episode with the fallen record
                recs += [rec] * (len(commands) - t - 1)
                break
        return {k: np.stack([r[k] for r in recs]) for k in recs[0]}

    def batch(self, commands: np.ndarray, forces: np.ndarray) -> dict:
        outs = [self.episode(cm, fo) for cm, fo in zip(commands, forces, strict=True)]
        return {k: np.stack([o[k] for o in outs]) for k in outs[0]}


# --------------------------------------------------------------------------- analysis
def step_averages(rec: dict, dt: float, t_from: float) -> np.ndarray:
    """Step-averaged velocities [n, 2] of the steps that ended after t_from (one per step)."""
    n = rec["num_steps"]
    ends = np.nonzero(np.diff(n) > 0)[0] + 1
    ends = ends[ends * dt >= t_from]
    return rec["step_velocity"][ends]


def tracking_errors(rec_b: dict, commands: np.ndarray, dt: float, t_from: float) -> list[dict]:
    rows = []
    for i in range(commands.shape[0]):
        rec = {k: v[i] for k, v in rec_b.items()}
        cmd = commands[i, 0]
        fell = bool(rec["fallen"][-1])
        avg = step_averages(rec, dt, t_from)
        if fell or len(avg) == 0:
            err = [float("inf"), float("inf")]
            mean_err = [float("inf"), float("inf")]
        else:
            err = np.mean(np.abs(avg - cmd[None]), axis=0).tolist()
            # The error of the mean velocity: drift only, the step-to-step sway averages out.
            mean_err = np.abs(np.mean(avg, axis=0) - cmd).tolist()
        rows.append(
            {
                "command_mps": cmd.tolist(),
                "fell": fell,
                "abs_error_mps": err,
                "max_abs_error_mps": max(err),
                "mean_velocity_error_mps": mean_err,
            }
        )
    return rows


def limit_cycle_metrics(rec: dict, dt: float, t_from: float) -> dict:
    """Spread of the joint state at left-stance starts, and left/right symmetry (rad)."""
    from hzd_mjx.hzd.controller import roles_from_legs

    n, stance = rec["num_steps"], rec["stance"]
    starts = np.nonzero(np.diff(n) > 0)[0] + 1
    starts = starts[starts * dt >= t_from]
    if bool(rec["fallen"][-1]) or len(starts) < 4:
        return {"limit_cycle_spread_rad": float("inf"), "limit_cycle_symmetry_error": float("inf")}
    left = [s for s in starts if stance[s] == 0]
    states = np.concatenate([rec["joint_pos"][left], 0.1 * rec["joint_vel"][left]], axis=1)
    spread = float(np.sqrt(np.mean(np.sum((states - states.mean(0)) ** 2, axis=1))))
    grid = np.linspace(0.0, 1.0, 21)
    per = {0: [], 1: []}
    for a, b in zip(starts[:-1], starts[1:], strict=True):
        st = int(stance[a])
        q = np.asarray(jax.vmap(roles_from_legs, in_axes=(0, None))(rec["joint_pos"][a:b], st))
        phase = np.linspace(0.0, 1.0, b - a)
        per[st].append(np.stack([np.interp(grid, phase, q[:, j]) for j in range(10)], axis=1))
    if not per[0] or not per[1]:
        sym = float("inf")
    else:
        sym = float(np.mean(np.abs(np.mean(per[0], 0) - np.mean(per[1], 0))))
    return {"limit_cycle_spread_rad": spread, "limit_cycle_symmetry_error": sym}


def largest_survived(magnitudes, fell) -> float:
    best = 0.0
    for mag, f in zip(magnitudes, fell, strict=True):
        if f:
            break
        best = float(mag)
    return best


def _constant(cmd, seconds, dt):
    return np.tile(np.asarray(cmd, np.float32)[None], (int(round(seconds / dt)), 1))


def _push_forces(direction, magnitude, proto: Protocol, dt):
    n = int(round(proto.push_episode_s / dt))
    f = np.zeros((n, 3), np.float32)
    a, b = (
        int(round(proto.push_start_s / dt)),
        int(round((proto.push_start_s + proto.push_duration_s) / dt)),
    )
    f[a:b, :2] = magnitude * np.asarray(direction, np.float32)
    return f


def run_tracking(sim, proto: Protocol, dt: float) -> tuple[list, dict, list[dict]]:
    """The tracking protocol: one constant-command episode per grid command, no force.

    `sim(commands [B, T, 2], forces [B, T, 3]) -> records` is an engine's batch runner.
    Returns (grid commands [(vx, vy)] in m/s, vx outer and vy inner; the records; their
    `tracking_errors` rows, in the same order).
    """
    cmds = [(vx, vy) for vx in proto.tracking_vx for vy in proto.tracking_vy]
    commands = np.stack([_constant(cm, proto.tracking_seconds, dt) for cm in cmds])
    rec = sim(commands, np.zeros(commands.shape[:2] + (3,), np.float32))
    return cmds, rec, tracking_errors(rec, commands, dt, proto.steady_state_from_s)


def evaluate_engine(engine: str, policy: _Policy, proto: Protocol, out_dir: Path, log) -> dict:
    dt = policy.env.dt
    if engine == "mjx":

        def sim(commands, forces):
            return run_mjx(policy, commands, forces)
    else:
        sim = _CMujoco(policy).batch
    result: dict = {}
    t0 = time.perf_counter()

    # 1. tracking
    cmds, rec, rows = run_tracking(sim, proto, dt)
    result["tracking"] = rows
    result["falls"] = int(sum(r["fell"] for r in rows))
    result["tracking_abs_error_max_mps"] = float(max(r["max_abs_error_mps"] for r in rows))
    result["tracking_mean_velocity_error_max_mps"] = float(
        max(max(r["mean_velocity_error_mps"]) for r in rows)
    )
    log(
        f"[{engine}] tracking: {result['falls']} falls in {len(rows)} episodes, "
        f"worst error {result['tracking_abs_error_max_mps']:.3f} m/s (of the mean velocity "
        f"{result['tracking_mean_velocity_error_max_mps']:.3f}) "
        f"({time.perf_counter() - t0:.0f} s)"
    )
    seg = int(round(proto.schedule_segment_s / dt))
    sched = np.repeat(np.asarray(proto.schedule, np.float32), seg, axis=0)[None]
    rec_s = sim(sched, np.zeros(sched.shape[:2] + (3,), np.float32))
    t = np.arange(sched.shape[1]) * dt
    result["schedule_fell"] = bool(rec_s["fallen"][0, -1])
    plot_tracking(
        t,
        sched[0],
        rec_s["velocity_filtered"][0],
        out_dir / f"tracking_{engine}.png",
        f"speed tracking ({engine})",
    )

    # 2. limit cycle at vx = 0.5: the tracking episode with that command
    i_lc = cmds.index((proto.limit_cycle_vx, 0.0)) if (proto.limit_cycle_vx, 0.0) in cmds else None
    if i_lc is None:
        lc_cmd = _constant((proto.limit_cycle_vx, 0.0), proto.tracking_seconds, dt)[None]
        rec_lc = sim(lc_cmd, np.zeros(lc_cmd.shape[:2] + (3,), np.float32))
        rec_lc = {k: v[0] for k, v in rec_lc.items()}
    else:
        rec_lc = {k: v[i_lc] for k, v in rec.items()}
    result.update(limit_cycle_metrics(rec_lc, dt, proto.steady_state_from_s))
    plot_limit_cycle(
        rec_lc,
        dt,
        proto.steady_state_from_s,
        out_dir / f"limit_cycle_{engine}.png",
        f"limit cycle at vx = {proto.limit_cycle_vx} m/s ({engine})",
    )

    # 3. pushes
    directions = {"forward": (1.0, 0.0), "backward": (-1.0, 0.0), "lateral": (0.0, 1.0)}
    walk = _constant((proto.push_walk_vx, 0.0), proto.push_episode_s, dt)
    pushes = {}
    resp_cmd = _constant((proto.response_vx, 0.0), proto.push_episode_s, dt)
    resp_f = _push_forces((-1.0, 0.0), proto.response_force_N, proto, dt)
    if engine == "mjx":  # every push episode, and the response episode, in one batch
        forces = [
            _push_forces(dr, mg, proto, dt)
            for dr in directions.values()
            for mg in proto.push_magnitudes_N
        ]
        commands = np.stack([walk] * len(forces) + [resp_cmd])
        rec_p = sim(commands, np.stack(forces + [resp_f]))
        fell_all = rec_p["fallen"][:-1, -1].reshape(len(directions), -1)
        rec_r = {k: v[-1:] for k, v in rec_p.items()}
        for (name, _), fell in zip(directions.items(), fell_all, strict=True):
            pushes[name] = largest_survived(proto.push_magnitudes_N, fell.tolist())
    else:  # sequential: stop at the first failure
        for name, direction in directions.items():
            fell = []
            for mg in proto.push_magnitudes_N:
                r = sim(walk[None], _push_forces(direction, mg, proto, dt)[None])
                fell.append(bool(r["fallen"][0, -1]))
                if fell[-1]:
                    break
            pushes[name] = largest_survived(proto.push_magnitudes_N, fell)
        rec_r = sim(resp_cmd[None], resp_f[None])
    for name, value in pushes.items():
        result[f"push_{name}_max_N"] = value
    log(f"[{engine}] pushes survived (N): {pushes} ({time.perf_counter() - t0:.0f} s)")
    t = np.arange(resp_cmd.shape[0]) * dt
    result["push_response_fell"] = bool(rec_r["fallen"][0, -1])
    plot_push(
        t,
        rec_r["velocity_filtered"][0],
        resp_f,
        out_dir / f"push_response_{engine}.png",
        f"{proto.response_force_N:g} N backward push at vx = {proto.response_vx} m/s ({engine})",
    )
    result["eval_wall_time_s"] = time.perf_counter() - t0
    return result


def acceptance(result: dict) -> dict:
    return {
        "no_falls": result["falls"] == 0,
        "tracking_error_le_0p1_mps": result["tracking_abs_error_max_mps"] <= 0.1,
        "push_forward_ge_40N": result["push_forward_max_N"] >= 40,
        "push_backward_ge_45N": result["push_backward_max_N"] >= 45,
    }


def render_video(policy: _Policy, out_dir: Path, seconds: float = 6.0) -> str:
    """Render the full model walking at 0.5 m/s with the offscreen renderer."""
    import imageio

    sim = _CMujoco(policy)
    frames = []
    renderer = mujoco.Renderer(sim.model, 240, 320)
    every = max(1, int(round((1 / 30) / policy.env.dt)))
    counter = {"i": 0}

    def grab(m, d):
        if counter["i"] % every == 0:
            renderer.update_scene(d, camera="track")
            frames.append(renderer.render())
        counter["i"] += 1

    sim.episode(
        _constant((0.5, 0.0), seconds, policy.env.dt),
        np.zeros((int(seconds / policy.env.dt), 3)),
        frames=grab,
    )
    renderer.close()
    path = out_dir / "walk.mp4"
    try:
        imageio.mimsave(path, frames, fps=1.0 / (every * policy.env.dt))
    except Exception:  # noqa: BLE001 - no ffmpeg backend: fall back to GIF
        path.unlink(missing_ok=True)
        path = out_dir / "walk.gif"
        imageio.mimsave(path, frames[::2], duration=2 * every * policy.env.dt, loop=0)
    return str(path)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m hzd_mjx.evaluate",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("run_dir", type=Path, help="run directory (params.npz, config.json)")
    parser.add_argument("--engines", nargs="+", default=list(ENGINES), choices=ENGINES)
    parser.add_argument("--quick", action="store_true", help="short protocol (smoke test)")
    parser.add_argument(
        "--nominal",
        action="store_true",
        help="evaluate the untrained nominal gait (writes into run_dir)",
    )
    parser.add_argument(
        "--video",
        action="store_true",
        help="render walk.mp4 or walk.gif (needs an OpenGL backend: MUJOCO_GL=egl on a GPU, "
        "MUJOCO_GL=osmesa with libosmesa6 on a CPU)",
    )
    parser.add_argument(
        "--params",
        type=Path,
        help="parameter file to evaluate instead of RUN_DIR/params.npz, e.g. "
        "RUN_DIR/params_first_tracking.npz (the run's config still applies)",
    )
    parser.add_argument(
        "--generation",
        type=int,
        help="evaluate the policy of the checkpoint kept at this generation (exported first "
        "to RUN_DIR/params_gen<N>.npz; results default to RUN_DIR/gen<N>/)",
    )
    parser.add_argument(
        "--out-dir", type=Path, help="where to write evaluation.json and plots (default RUN_DIR)"
    )
    args = parser.parse_args(argv)
    if args.generation is not None and (args.params is not None or args.nominal):
        parser.error("--generation cannot be combined with --params or --nominal")
    run_dir = args.run_dir
    out_dir = args.out_dir or (
        run_dir / f"gen{args.generation}" if args.generation is not None else run_dir
    )
    try:
        if args.nominal:
            policy = _Policy(None)
        else:
            if not run_dir.is_dir():
                raise FileNotFoundError(f"run directory {run_dir} does not exist")
            if args.generation is not None:
                args.params = es_train.export_generation_params(run_dir, args.generation)
                print(f"exported generation {args.generation} to {args.params}", flush=True)
            params_path = args.params or run_dir / "params.npz"
            params, params_meta = load_params_portable(params_path, expected_dim=5069)
            policy = _Policy(run_dir, np.asarray(params))
    except (FileNotFoundError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    out_dir.mkdir(parents=True, exist_ok=True)
    proto = QUICK if args.quick else Protocol()
    summary: dict = {"protocol": dataclasses.asdict(proto)}
    if args.nominal:
        summary.update({"train_wall_time_s": None, "train_device": None, "train_samples": None})
    else:
        # Totals over every stage behind the file: a fine-tuned policy counts its pretraining.
        prov = params_provenance(params_path)
        summary.update({k: prov[k] for k in ("train_wall_time_s", "train_device", "train_samples")})
        summary["train_stages"] = prov["stages"]
    if args.params is not None:
        summary["params_file"] = str(args.params)
        if "generation" in params_meta:
            summary["train_generation"] = params_meta["generation"]
    for engine in args.engines:
        res = evaluate_engine(engine, policy, proto, out_dir, lambda m: print(m, flush=True))
        res["acceptance"] = acceptance(res)
        summary[engine] = res
    if args.video:
        try:
            summary["video"] = render_video(policy, out_dir)
        except Exception as err:  # noqa: BLE001 - rendering needs a GL context
            summary["video"] = f"unavailable: {err}"
    (out_dir / "evaluation.json").write_text(json.dumps(summary, indent=2, default=float))
    for engine in args.engines:
        r = summary[engine]
        print(
            f"{engine}: falls {r['falls']}, "
            f"worst tracking error {r['tracking_abs_error_max_mps']:.3f} m/s, "
            f"push fwd/back/lat {r['push_forward_max_N']:g}/{r['push_backward_max_N']:g}/"
            f"{r['push_lateral_max_N']:g} N, symmetry {r['limit_cycle_symmetry_error']:.3f} rad"
        )
    print(f"wrote {out_dir / 'evaluation.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

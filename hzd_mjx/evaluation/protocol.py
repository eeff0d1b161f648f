"""The evaluation protocol: the paper's three results, run on one engine (defaults of
`Protocol`; `QUICK` is a short one for smoke tests).

1. speed tracking (paper Fig. 3): one 20 s episode per constant command on a grid over
   vx ∈ [-0.5, 1.0], vy ∈ [-0.3, 0.3] m/s; the error of a command is the mean absolute
   difference between the step-averaged pelvis velocity (the mean over each walking step,
   which removes the natural within-step sway) and the command over the last 10 s, per
   axis (`tracking_abs_error_max_mps`, the acceptance measure); beside it the error of the
   mean velocity over those 10 s (`tracking_mean_velocity_error_max_mps`: drift only, the
   step-to-step sway averages out); plus one episode through a schedule of changing
   commands, plotted.
2. limit cycle (Fig. 4): the tracking episode at vx = 0.5 m/s; phase portraits q vs q̇ of
   the left and right hip roll, hip pitch and knee over the last 10 s. Convergence: RMS
   spread of the joint state at successive left-stance starts; symmetry: mean
   |left-stance step − mirrored right-stance step| of the joint trajectories resampled on
   the phase (rad).
3. push robustness (Fig. 5): walk at vx = 0.5 m/s, a constant horizontal force at the
   pelvis for 0.5 s starting at t = 4 s, then walk to t = 10 s; a push is survived if the
   robot does not fall. The magnitude is swept in 5 N steps forward, backward and
   sideways (+y); the result is the largest magnitude survived below the first failure.
   The velocity response to a 25 N backward push at vx = 0.8 m/s is plotted.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from hzd_mjx.evaluation.engines import EvalPolicy, MJXEngine, make_engine
from hzd_mjx.evaluation.metrics import (
    largest_survived,
    limit_cycle_metrics,
    tracking_errors,
    tracking_summary,
)
from hzd_mjx.evaluation.plots import plot_limit_cycle, plot_push, plot_tracking

#: Push directions in the heading frame (unit vectors in x, y).
PUSH_DIRECTIONS = {"forward": (1.0, 0.0), "backward": (-1.0, 0.0), "lateral": (0.0, 1.0)}


@dataclasses.dataclass(frozen=True)
class Protocol:
    """Durations (s), commands (m/s) and forces (N) of the three protocols."""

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


#: A short protocol (smoke test, `--quick`).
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


def constant_command(cmd, seconds: float, dt: float) -> np.ndarray:
    """`cmd` (vx, vy) held for `seconds`: [T, 2] float32 at ticks of `dt`."""
    return np.tile(np.asarray(cmd, np.float32)[None], (int(round(seconds / dt)), 1))


def push_forces(direction, magnitude: float, proto: Protocol, dt: float) -> np.ndarray:
    """Pelvis force [T, 3] (N) of one push episode: `magnitude` along `direction` (x, y)
    from `proto.push_start_s` for `proto.push_duration_s`, zero elsewhere."""
    f = np.zeros((int(round(proto.push_episode_s / dt)), 3), np.float32)
    a = int(round(proto.push_start_s / dt))
    b = int(round((proto.push_start_s + proto.push_duration_s) / dt))
    f[a:b, :2] = magnitude * np.asarray(direction, np.float32)
    return f


def _no_force(commands: np.ndarray) -> np.ndarray:
    return np.zeros(commands.shape[:2] + (3,), np.float32)


def run_tracking(sim, proto: Protocol, dt: float) -> tuple[list, dict, list[dict]]:
    """The tracking protocol: one constant-command episode per grid command, no force.

    `sim(commands [B, T, 2], forces [B, T, 3]) -> records` is an engine's batch runner.
    Returns (grid commands [(vx, vy)] in m/s, vx outer and vy inner; the records; their
    `tracking_errors` rows, in the same order).
    """
    cmds = [(vx, vy) for vx in proto.tracking_vx for vy in proto.tracking_vy]
    commands = np.stack([constant_command(cm, proto.tracking_seconds, dt) for cm in cmds])
    rec = sim(commands, _no_force(commands))
    return cmds, rec, tracking_errors(rec, commands, dt, proto.steady_state_from_s)


def run_schedule(sim, proto: Protocol, dt: float) -> tuple[np.ndarray, dict]:
    """One episode through `proto.schedule`: (commands [T, 2], its records [T, ...])."""
    seg = int(round(proto.schedule_segment_s / dt))
    sched = np.repeat(np.asarray(proto.schedule, np.float32), seg, axis=0)[None]
    rec = sim(sched, _no_force(sched))
    return sched[0], {k: v[0] for k, v in rec.items()}


def limit_cycle_episode(sim, proto: Protocol, dt: float, cmds: list, rec: dict) -> dict:
    """The records [T, ...] at (limit_cycle_vx, 0): the tracking episode (`cmds`, `rec`
    from `run_tracking`) where the grid holds that command, else a new episode."""
    target = (proto.limit_cycle_vx, 0.0)
    if target in cmds:
        return {k: v[cmds.index(target)] for k, v in rec.items()}
    cmd = constant_command(target, proto.tracking_seconds, dt)[None]
    return {k: v[0] for k, v in sim(cmd, _no_force(cmd)).items()}


def run_pushes(engine, proto: Protocol, dt: float) -> tuple[dict, np.ndarray, dict]:
    """The push protocol: (the largest push survived (N) per direction of
    `PUSH_DIRECTIONS`; the response episode's forces [T, 3] and records [T, ...]).

    The MJX engine runs every magnitude and the response episode in one batch (one
    compilation); the others run one episode at a time and stop a direction at its first
    fall."""
    walk = constant_command((proto.push_walk_vx, 0.0), proto.push_episode_s, dt)
    resp_cmd = constant_command((proto.response_vx, 0.0), proto.push_episode_s, dt)
    resp_f = push_forces(PUSH_DIRECTIONS["backward"], proto.response_force_N, proto, dt)
    mags = proto.push_magnitudes_N
    if isinstance(engine, MJXEngine):
        forces = [push_forces(d, m, proto, dt) for d in PUSH_DIRECTIONS.values() for m in mags]
        rec = engine.batch(np.stack([walk] * len(forces) + [resp_cmd]), np.stack(forces + [resp_f]))
        fell = rec["fallen"][:-1, -1].reshape(len(PUSH_DIRECTIONS), len(mags))
        pushes = {
            name: largest_survived(mags, f.tolist())
            for name, f in zip(PUSH_DIRECTIONS, fell, strict=True)
        }
        return pushes, resp_f, {k: v[-1] for k, v in rec.items()}
    pushes = {}
    for name, direction in PUSH_DIRECTIONS.items():
        fell = []
        for m in mags:
            rec = engine.batch(walk[None], push_forces(direction, m, proto, dt)[None])
            fell.append(bool(rec["fallen"][0, -1]))
            if fell[-1]:
                break
        pushes[name] = largest_survived(mags, fell)
    rec = engine.batch(resp_cmd[None], resp_f[None])
    return pushes, resp_f, {k: v[0] for k, v in rec.items()}


def evaluate_engine(engine: str, policy: EvalPolicy, proto: Protocol, out_dir: Path, log) -> dict:
    """Run the three protocols on `engine` (a name of `engines.ENGINES`); write its plots
    into `out_dir`; return the result (the keys of one engine in evaluation.json)."""
    dt = policy.env.dt
    eng = make_engine(engine, policy)
    t0 = time.perf_counter()

    cmds, rec, rows = run_tracking(eng.batch, proto, dt)
    result = tracking_summary(rows)
    log(
        f"[{engine}] tracking: {result['falls']} falls in {len(rows)} episodes, "
        f"worst error {result['tracking_abs_error_max_mps']:.3f} m/s (of the mean velocity "
        f"{result['tracking_mean_velocity_error_max_mps']:.3f}) "
        f"({time.perf_counter() - t0:.0f} s)"
    )
    sched, rec_s = run_schedule(eng.batch, proto, dt)
    result["schedule_fell"] = bool(rec_s["fallen"][-1])
    t = np.arange(sched.shape[0]) * dt
    title = f"speed tracking ({engine})"
    plot_tracking(t, sched, rec_s["velocity_filtered"], out_dir / f"tracking_{engine}.png", title)

    rec_lc = limit_cycle_episode(eng.batch, proto, dt, cmds, rec)
    result.update(limit_cycle_metrics(rec_lc, dt, proto.steady_state_from_s))
    title = f"limit cycle at vx = {proto.limit_cycle_vx} m/s ({engine})"
    path = out_dir / f"limit_cycle_{engine}.png"
    plot_limit_cycle(rec_lc, dt, proto.steady_state_from_s, path, title)

    pushes, force, rec_r = run_pushes(eng, proto, dt)
    result.update({f"push_{name}_max_N": value for name, value in pushes.items()})
    log(f"[{engine}] pushes survived (N): {pushes} ({time.perf_counter() - t0:.0f} s)")
    result["push_response_fell"] = bool(rec_r["fallen"][-1])
    t = np.arange(force.shape[0]) * dt
    title = f"{proto.response_force_N:g} N backward push at vx = {proto.response_vx} m/s ({engine})"
    path = out_dir / f"push_response_{engine}.png"
    plot_push(t, rec_r["velocity_filtered"], force, path, title)
    result["eval_wall_time_s"] = time.perf_counter() - t0
    return result

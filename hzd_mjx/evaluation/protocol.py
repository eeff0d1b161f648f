"""The evaluation protocol: the paper's three results, run on one engine (defaults of
`Protocol`; `QUICK` is a short one for smoke tests).

1. speed tracking (paper Fig. 3): one 20 s episode per constant command on a grid over
   vx ∈ [-0.5, 1.0], vy ∈ [-0.3, 0.3] m/s; the error of a command is the mean absolute
   difference between the step-averaged pelvis velocity (the mean over each walking step,
   which removes the natural within-step sway) and the command over the last 10 s, per
   axis (`tracking_abs_error_max_mps`, the acceptance measure); beside it the error of the
   mean velocity over those 10 s (`tracking_mean_velocity_error_max_mps`: drift only, the
   step-to-step sway averages out); plus one episode through a schedule of changing
   commands, plotted. The grid follows the run's command ranges (`tracking_grid`): vx
   also at `tracking_vx_fast` (1.25, 1.5 m/s) where the run's vx range reaches them, and
   for a run that turns the yaw rates `turning_yaw_rate` (±0.5 rad/s) at each vx of
   `turning_vx` (0, 0.5 m/s), with the yaw-rate error (rad/s, step-averaged yaw rate vs
   command) beside vx and vy; its schedule is then `turning_schedule`, also drawn from
   above (the pelvis path walked against the one commanded).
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

from hzd_mjx.cassie import commands as commands_lib
from hzd_mjx.evaluation.engines import EvalPolicy, MJXEngine, make_engine
from hzd_mjx.evaluation.metrics import (
    largest_survived,
    limit_cycle_metrics,
    tracking_acceptance,
    tracking_errors,
    tracking_summary,
)
from hzd_mjx.evaluation.plots import plot_limit_cycle, plot_path, plot_push, plot_tracking

#: Push directions in the heading frame (unit vectors in x, y).
PUSH_DIRECTIONS = {"forward": (1.0, 0.0), "backward": (-1.0, 0.0), "lateral": (0.0, 1.0)}


@dataclasses.dataclass(frozen=True)
class Protocol:
    """Durations (s), commands (m/s) and forces (N) of the three protocols."""

    tracking_seconds: float = 20.0
    steady_state_from_s: float = 10.0
    tracking_vx: tuple = (-0.5, -0.25, 0.0, 0.25, 0.5, 0.75, 1.0)
    tracking_vy: tuple = (-0.3, 0.0, 0.3)
    tracking_vx_fast: tuple = (1.25, 1.5)
    turning_vx: tuple = (0.0, 0.5)
    turning_yaw_rate: tuple = (-0.5, 0.5)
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
    turning_schedule: tuple = (
        (0.5, 0.0, 0.0),
        (0.5, 0.0, 0.3),
        (0.5, 0.0, -0.3),
        (0.0, 0.0, 0.5),
    )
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
    tracking_vx_fast=(1.5,),
    turning_vx=(0.5,),
    turning_yaw_rate=(0.5,),
    schedule=((0.0, 0.0), (0.5, 0.0)),
    turning_schedule=((0.5, 0.0, 0.0), (0.5, 0.0, 0.5)),
    schedule_segment_s=2.0,
    push_start_s=2.0,
    push_episode_s=4.0,
    push_magnitudes_N=(0, 20, 40),
)


def constant_command(cmd, seconds: float, dt: float) -> np.ndarray:
    """`cmd` (vx, vy[, yaw_rate]) held for `seconds`: [T, 2 or 3] float32 at ticks of `dt`."""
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


def tracking_grid(proto: Protocol, command_cfg=None) -> list[tuple]:
    """The tracking commands for a run of ``env.command`` section `command_cfg` (None: the
    default ranges): (vx, vy) on `tracking_vx` (with those of `tracking_vx_fast` within the
    run's vx range) x `tracking_vy`, vx outer; for a run that turns every command gains its
    yaw rate (0) and (vx, 0, ω) follow for vx in `turning_vx`, ω in `turning_yaw_rate`
    within the run's yaw-rate range."""
    cfg = command_cfg or commands_lib.default_command_config()
    top = float(cfg.vx_range_mps[1])
    vxs = tuple(proto.tracking_vx) + tuple(v for v in proto.tracking_vx_fast if v <= top + 1e-9)
    cmds = [(vx, vy) for vx in vxs for vy in proto.tracking_vy]
    if not commands_lib.turns(cfg):
        return cmds
    lo, hi = (float(v) for v in cfg.yaw_rate_range_radps)
    rates = [w for w in proto.turning_yaw_rate if lo - 1e-9 <= w <= hi + 1e-9]
    return [(*c, 0.0) for c in cmds] + [(vx, 0.0, w) for vx in proto.turning_vx for w in rates]


def run_tracking(sim, proto: Protocol, dt: float, command_cfg=None) -> tuple[list, dict, list]:
    """The tracking protocol: one constant-command episode per grid command, no force.

    `sim(commands [B, T, 2 or 3], forces [B, T, 3]) -> records` is an engine's batch
    runner; `command_cfg` the run's ``env.command`` (`tracking_grid`). Returns (grid
    commands [(vx, vy[, yaw_rate])] in m/s (rad/s); the records; their `tracking_errors`
    rows, in the same order).
    """
    cmds = tracking_grid(proto, command_cfg)
    commands = np.stack([constant_command(cm, proto.tracking_seconds, dt) for cm in cmds])
    rec = sim(commands, _no_force(commands))
    return cmds, rec, tracking_errors(rec, commands, dt, proto.steady_state_from_s)


def run_schedule(sim, proto: Protocol, dt: float, turning: bool = False) -> tuple[np.ndarray, dict]:
    """One episode through `proto.schedule` (`turning_schedule` for a run that turns):
    (commands [T, 2 or 3], its records [T, ...])."""
    seg = int(round(proto.schedule_segment_s / dt))
    schedule = proto.turning_schedule if turning else proto.schedule
    sched = np.repeat(np.asarray(schedule, np.float32), seg, axis=0)[None]
    rec = sim(sched, _no_force(sched))
    return sched[0], {k: v[0] for k, v in rec.items()}


def limit_cycle_episode(sim, proto: Protocol, dt: float, cmds: list, rec: dict) -> dict:
    """The records [T, ...] at (limit_cycle_vx, 0): the tracking episode (`cmds`, `rec`
    from `run_tracking`) where the grid holds that command, else a new episode."""
    target = (proto.limit_cycle_vx, 0.0)
    for i, cm in enumerate(cmds):
        if tuple(cm) in (target, (*target, 0.0)):
            return {k: v[i] for k, v in rec.items()}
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


def evaluate_engine(
    engine: str, policy: EvalPolicy, proto: Protocol, out_dir: Path, log, fail_fast: bool = False
) -> dict:
    """Run the three protocols on `engine` (a name of `engines.ENGINES`); write its plots
    into `out_dir`; return the result (the keys of one engine in evaluation.json).

    `fail_fast`: stop after the speed-tracking test when it already misses the acceptance
    (`tracking_acceptance`): the result then has the tracking keys, ``stopped`` (why) and
    ``eval_wall_time_s`` only. The rest costs most of the time (the pushes), and a policy
    that misses the acceptance there cannot pass whatever the rest finds."""
    dt = policy.env.dt
    eng = make_engine(engine, policy)
    t0 = time.perf_counter()

    command_cfg = policy.env.config.command
    turning = commands_lib.turns(command_cfg)
    cmds, rec, rows = run_tracking(eng.batch, proto, dt, command_cfg)
    result = tracking_summary(rows)
    log(
        f"[{engine}] tracking: {result['falls']} falls in {len(rows)} episodes, "
        f"worst error {result['tracking_abs_error_max_mps']:.3f} m/s (of the mean velocity "
        f"{result['tracking_mean_velocity_error_max_mps']:.3f}) "
        + (
            f"yaw rate {result['tracking_yaw_rate_error_max_radps']:.3f} rad/s (of the mean "
            f"{result['tracking_mean_yaw_rate_error_max_radps']:.3f}) "
            if "tracking_yaw_rate_error_max_radps" in result
            else ""
        )
        + f"({time.perf_counter() - t0:.0f} s)"
    )
    if fail_fast and not all(tracking_acceptance(result).values()):
        result["stopped"] = "the speed-tracking test missed the acceptance; the rest not run"
        result["eval_wall_time_s"] = time.perf_counter() - t0
        log(f"[{engine}] {result['stopped']} (fail fast)")
        return result
    sched, rec_s = run_schedule(eng.batch, proto, dt, turning)
    result["schedule_fell"] = bool(rec_s["fallen"][-1])
    t = np.arange(sched.shape[0]) * dt
    title = f"speed tracking ({engine})"
    path = out_dir / f"tracking_{engine}.png"
    plot_tracking(t, sched, rec_s["velocity_filtered"], path, title, rec_s["rpy"][:, 2])
    if turning:
        title = f"turning schedule from above ({engine})"
        plot_path(t, sched, rec_s, out_dir / f"path_{engine}.png", title)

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

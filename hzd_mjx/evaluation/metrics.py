"""The evaluation's numbers, computed from an engine's records (numpy, host side).

Records are `hzd_mjx.evaluation.engines.record` dicts, per control tick of `dt` seconds;
`t_from` (s) starts the steady-state window. A command with a yaw rate (vx, vy, yaw_rate)
adds the yaw rate's errors (rad/s, from the walking steps' average yaw rate) beside those
of vx and vy; a planar one leaves every key as it was.
"""

from __future__ import annotations

import jax
import numpy as np

from hzd_mjx.cassie.tracking import steady_state_tracking_error
from hzd_mjx.hzd.controller import roles_from_legs


def _step_ends(rec: dict, dt: float, t_from: float) -> np.ndarray:
    """Tick indices [n] at which a walking step ended, at or after `t_from`."""
    ends = np.nonzero(np.diff(rec["num_steps"]) > 0)[0] + 1
    return ends[ends * dt >= t_from]


def step_averages(rec: dict, dt: float, t_from: float) -> np.ndarray:
    """Step-averaged velocities [n, 2] (m/s) of the steps that ended after t_from (one per
    step: the mean over each walking step removes the within-step sway)."""
    return rec["step_velocity"][_step_ends(rec, dt, t_from)]


def tracking_errors(rec_b: dict, commands: np.ndarray, dt: float, t_from: float) -> list[dict]:
    """One row per episode of a batch of constant-command episodes (commands [B, T, 2 or
    3]): ``abs_error_mps`` [2] = mean |step average - command| per axis over the steady
    window (the training's `steady_state_tracking_error`), ``mean_velocity_error_mps`` [2]
    = |mean of the step averages - command| (drift only, the step-to-step sway averages
    out); with a yaw rate, ``abs_error_yaw_rate_radps`` and ``mean_yaw_rate_error_radps``
    the same of the step-averaged yaw rate (rad/s); all inf after a fall or with no step
    measured."""
    rows = []
    for i in range(commands.shape[0]):
        rec = {k: v[i] for k, v in rec_b.items()}
        cmd = commands[i, 0]
        down = bool(rec["fallen"][-1])
        avg = step_averages(rec, dt, t_from)
        err_sum = np.sum(np.abs(avg - cmd[None, :2]), axis=0)
        err = np.asarray(steady_state_tracking_error(err_sum, np.float32(len(avg)), down))
        err = err.tolist()
        if down or len(avg) == 0:
            mean_err = [float("inf"), float("inf")]
        else:
            mean_err = np.abs(np.mean(avg, axis=0) - cmd[:2]).tolist()
        rows.append(
            {
                "command_mps": cmd.tolist(),
                "fell": down,
                "abs_error_mps": err,
                "max_abs_error_mps": max(err),
                "mean_velocity_error_mps": mean_err,
            }
        )
        if len(cmd) == 3:
            rows[-1].update(_yaw_rate_errors(rec, float(cmd[2]), dt, t_from, down))
    return rows


def _yaw_rate_errors(rec: dict, command: float, dt: float, t_from: float, down: bool) -> dict:
    """The yaw-rate errors (rad/s) of one episode: mean |step average - command| and
    |mean step average - command| over the steady window; inf after a fall or no step."""
    avg = rec["step_yaw_rate"][_step_ends(rec, dt, t_from)]
    if down or len(avg) == 0:
        return {"abs_error_yaw_rate_radps": float("inf"), "mean_yaw_rate_error_radps": float("inf")}
    return {
        "abs_error_yaw_rate_radps": float(np.mean(np.abs(avg - command))),
        "mean_yaw_rate_error_radps": float(abs(np.mean(avg) - command)),
    }


def tracking_summary(rows: list[dict]) -> dict:
    """The tracking result of `tracking_errors` rows: the rows, falls and the worst errors
    (`tracking_abs_error_max_mps` is the acceptance measure; with yaw-rate commands
    `tracking_yaw_rate_error_max_radps` too, and beside it the drift only,
    `tracking_mean_yaw_rate_error_max_radps`: a gait whose pelvis yaws one way on a left
    step and back on a right one has a step-averaged yaw rate that alternates about the
    command, which the first counts and the second averages out)."""
    out = {
        "tracking": rows,
        "falls": int(sum(r["fell"] for r in rows)),
        "tracking_abs_error_max_mps": float(max(r["max_abs_error_mps"] for r in rows)),
        "tracking_mean_velocity_error_max_mps": float(
            max(max(r["mean_velocity_error_mps"]) for r in rows)
        ),
    }
    yaw = [r["abs_error_yaw_rate_radps"] for r in rows if "abs_error_yaw_rate_radps" in r]
    if yaw:
        out["tracking_yaw_rate_error_max_radps"] = float(max(yaw))
        drift = [r["mean_yaw_rate_error_radps"] for r in rows if "mean_yaw_rate_error_radps" in r]
        out["tracking_mean_yaw_rate_error_max_radps"] = float(max(drift))
    return out


def limit_cycle_metrics(rec: dict, dt: float, t_from: float) -> dict:
    """Spread of the joint state at left-stance starts (RMS distance to their mean; joint
    velocities weighted 0.1 s) and left/right symmetry: mean |left-stance step - mirrored
    right-stance step| of the joint trajectories resampled on the phase (rad). Both inf
    after a fall or with fewer than 4 steps in the window."""
    stance = rec["stance"]
    starts = _step_ends(rec, dt, t_from)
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
    """The largest magnitude survived below the first failure (0 if the first fails)."""
    best = 0.0
    for mag, f in zip(magnitudes, fell, strict=True):
        if f:
            break
        best = float(mag)
    return best


def tracking_acceptance(result: dict) -> dict:
    """The part of the acceptance the speed-tracking test decides (`result` needs only its
    keys): no falls, tracking within 0.1 m/s, and the yaw rate within 0.05 rad/s where it
    was commanded."""
    out = {
        "no_falls": result["falls"] == 0,
        "tracking_error_le_0p1_mps": result["tracking_abs_error_max_mps"] <= 0.1,
    }
    if "tracking_yaw_rate_error_max_radps" in result:
        out["yaw_rate_error_le_0p05_radps"] = result["tracking_yaw_rate_error_max_radps"] <= 0.05
    return out


def acceptance(result: dict) -> dict:
    """The acceptance of one engine's result: `tracking_acceptance`, and pushes of 40 N
    forward and 45 N backward survived."""
    tracking = tracking_acceptance(result)
    out = {
        "no_falls": tracking.pop("no_falls"),
        "tracking_error_le_0p1_mps": tracking.pop("tracking_error_le_0p1_mps"),
        "push_forward_ge_40N": result["push_forward_max_N"] >= 40,
        "push_backward_ge_45N": result["push_backward_max_N"] >= 45,
    }
    return {**out, **tracking}  # the keys in the order evaluation.json has always had

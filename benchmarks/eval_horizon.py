"""The in-training tracking evaluation of a policy at several episode lengths.

    python -m benchmarks.eval_horizon RUN_DIR [--params P] [--ticks 500 1000 1500] [--write]

A run's ``eval/meets_tracking`` and the acceptance's tracking test measure the same error
(the mean over walking steps of |step-averaged velocity - command|, per axis, over the
second half of an episode), but on episodes of different lengths: the in-training one on
`train.eval_episode_length_ticks` (the `fast` preset: 500 ticks, 10 s), the acceptance on
20 s (`hzd_mjx.evaluation.protocol`). A gait whose lateral velocity drifts slowly can meet
the first and miss the second. This runs the run's own in-training evaluation
(`hzd_mjx.cassie.tracking.make_tracking_eval_fn`, its commands and tolerance, and the key
training evaluated that generation with) on this machine at each length in `--ticks`, and
prints, per length, the worst steady-state error (m/s, and per axis), the commands within
tolerance and the falls. The acceptance's worst tracking error of the same policy is
printed beside it when an ``evaluation.json`` sits next to the parameters. ``--write``
keeps the JSON under benchmarks/results/ with a line in RESULTS.md.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import jax

from benchmarks.common import write_results
from hzd_mjx.cassie import tracking
from hzd_mjx.evaluation import load_inputs
from hzd_mjx.runs.config import load_run_config

KEYS = (
    "eval/tracking_error_max_mps",
    "eval/tracking_error_max_vx_mps",
    "eval/tracking_error_max_vy_mps",
    "eval/commands_within_tolerance",
    "eval/falls",
    "eval/worst_command_vx_mps",
    "eval/worst_command_vy_mps",
)
#: the acceptance's tracking figure in evaluation.json (m/s; `hzd_mjx.evaluation.protocol`)
ACCEPTANCE_KEY = "tracking_abs_error_max_mps"


def eval_key(seed: int, generation: int | None) -> jax.Array:
    """The key training evaluated `generation` with (`es.train.make_trainer`:
    ``fold_in(k_eval, generation)``, ``k_eval = split(PRNGKey(seed), 3)[2]``); `k_eval`
    itself for a parameter file that names no generation."""
    k_eval = jax.random.split(jax.random.PRNGKey(seed), 3)[2]
    return k_eval if generation is None else jax.random.fold_in(k_eval, generation)


def horizon_row(env, spec, train_cfg, params, key, ticks: int) -> dict:
    """The in-training evaluation of `params` with episodes of `ticks` control ticks."""
    cfg = train_cfg.copy_and_resolve_references()
    cfg.eval_episode_length_ticks = ticks
    t0 = time.perf_counter()
    metrics = jax.jit(tracking.make_tracking_eval_fn(env, spec, cfg))(params, key)
    row = {k.removeprefix("eval/"): float(metrics[k]) for k in KEYS}
    return {
        "ticks": ticks,
        "seconds": ticks * float(env.dt),
        **row,
        "meets_tracking": bool(metrics["eval/meets_tracking"]),
        "wall_time_s": time.perf_counter() - t0,
    }


def acceptance_errors(params_path: Path) -> dict:
    """The acceptance's worst tracking error per engine (m/s) of the policy in
    `params_path`, from the evaluation.json `hzd_mjx.evaluate` wrote for it (``gen<N>/``
    beside ``params_gen<N>.npz``, the run directory's own beside ``params.npz``), if any."""
    if params_path.stem == "params":
        path = params_path.parent / "evaluation.json"
    else:
        path = params_path.parent / params_path.stem.removeprefix("params_") / "evaluation.json"
    if not path.is_file():
        return {}
    data = json.loads(path.read_text())
    return {
        name: data[name][ACCEPTANCE_KEY]
        for name in ("mjx", "mujoco_full")
        if isinstance(data.get(name), dict) and ACCEPTANCE_KEY in data[name]
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("run_dir", type=Path, help="run directory (config.json, params.npz)")
    p.add_argument("--params", type=Path, help="parameter file (default RUN_DIR/params.npz)")
    p.add_argument("--ticks", type=int, nargs="+", default=[500, 1000, 1500])
    p.add_argument("--write", action="store_true", help="keep the JSON, a line in RESULTS.md")
    args = p.parse_args(argv)
    if any(t < 2 for t in args.ticks):
        p.error(f"--ticks must be at least 2 (the second half is judged), got {args.ticks}")
    try:
        if not args.run_dir.is_dir():
            raise ValueError(f"run directory {args.run_dir} does not exist")
        if not (args.run_dir / "config.json").is_file():
            # the in-training evaluation is the run's own: its commands, tolerance, seed
            raise ValueError(f"{args.run_dir}: no config.json (not a training run's directory)")
        inputs = load_inputs(args.run_dir, args.params)  # names a bad file or config key
        train_cfg = load_run_config(args.run_dir).train
    except (FileNotFoundError, ValueError) as err:  # EvaluationInputError, CheckpointError
        print(f"error: {err}", file=sys.stderr)
        return 2
    policy = inputs.policy
    key = eval_key(int(train_cfg.seed), inputs.params_meta.get("generation"))
    rows = []
    for ticks in args.ticks:
        r = horizon_row(policy.env, policy.spec, train_cfg, policy.params, key, ticks)
        rows.append(r)
        print(
            f"{ticks} ticks ({r['seconds']:g} s): worst {r['tracking_error_max_mps']:.3f} m/s "
            f"(vx {r['tracking_error_max_vx_mps']:.3f}, vy {r['tracking_error_max_vy_mps']:.3f}) "
            f"at ({r['worst_command_vx_mps']:+.2f}, {r['worst_command_vy_mps']:+.2f}), "
            f"{r['commands_within_tolerance']:.0f} within {train_cfg.tracking_tolerance_mps} m/s, "
            f"{r['falls']:.0f} falls ({r['wall_time_s']:.0f} s)",
            flush=True,
        )
    accepted = acceptance_errors(inputs.params_path)
    if accepted:
        print("acceptance worst tracking error (20 s, from 10 s): " + ", ".join(
            f"{k} {v:.3f} m/s" for k, v in accepted.items()))  # fmt: skip
    if args.write:
        summary = f"{inputs.params_path}: in-training worst steady error " + ", ".join(
            f"{r['tracking_error_max_mps']:.3f} m/s at {r['ticks']} ticks" for r in rows
        )
        if accepted:
            summary += "; acceptance " + ", ".join(f"{k} {v:.3f}" for k, v in accepted.items())
        payload = {
            "command": "python -m benchmarks.eval_horizon " + " ".join(argv or sys.argv[1:]),
            "params": str(inputs.params_path),
            "tolerance_mps": float(train_cfg.tracking_tolerance_mps),
            "rows": rows,
            "acceptance_tracking_error_max_mps": accepted,
        }
        print(f"wrote {write_results('eval_horizon', payload, summary)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

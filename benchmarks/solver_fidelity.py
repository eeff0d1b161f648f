"""What fewer MJX solver iterations do to a trained policy's walking (the speed lever's cost).

    python -m benchmarks.solver_fidelity experiments/paper_h100_mirror_5min

`benchmarks/levers.py` measures how much faster an ES generation runs with fewer Newton /
line-search iterations than the training model's 4 / 8. This script measures what the
motion loses: the policy of RUN_DIR walks the evaluation's 21 tracking commands (20 s each,
`hzd_mjx.evaluation.Protocol`) in the MJX training model once per solver setting, and each
setting is compared with the shipped one: falls, the tracking error of every command
(step-averaged, last 10 s, as in the evaluation), and the largest change of any command's
steady-state mean velocity. Runs on CPU (about 30 s per setting on 2 cores after
compilation). Results: benchmarks/results/solver_fidelity-*.json and a RESULTS.md line.
"""

import argparse
from pathlib import Path

import numpy as np

#: (Newton iterations, line-search iterations); the first is the training model's, the
#: second (more iterations, closer to the converged contact solution) is the control: how
#: far a change of solver moves the walking when it is no less accurate.
SETTINGS = ((4, 8), (8, 16), (2, 4), (1, 2))


def _track(run_dir: Path, iterations: int, ls_iterations: int) -> dict:
    from benchmarks.common import set_solver_iterations
    from hzd_mjx import evaluation

    policy = evaluation.load_inputs(run_dir).policy
    set_solver_iterations(policy.env, iterations, ls_iterations)
    proto = evaluation.Protocol()
    dt = policy.env.dt
    cmds, rec, rows = evaluation.run_tracking(evaluation.MJXEngine(policy).batch, proto, dt)
    summary = evaluation.tracking_summary(rows)
    # Steady-state mean velocity per command [21, 2] (m/s): the last 10 s of each episode.
    steady = rec["velocity"][:, int(proto.steady_state_from_s / dt) :].mean(axis=1)
    return {
        "iterations": iterations,
        "ls_iterations": ls_iterations,
        "falls": summary["falls"],
        "fell": [bool(r["fell"]) for r in rows],
        "tracking_abs_error_max_mps": summary["tracking_abs_error_max_mps"],
        "tracking_abs_error_per_command_mps": [r["max_abs_error_mps"] for r in rows],
        "steady_velocity_mps": np.asarray(steady).tolist(),
        "commands_mps": [list(c) for c in cmds],
    }


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("run_dir", type=Path, help="run or experiment directory (params.npz)")
    args = parser.parse_args()
    if not (args.run_dir / "params.npz").is_file():
        parser.error(f"no params.npz in {args.run_dir}")

    from benchmarks.common import write_results

    rows = []
    for it, ls in SETTINGS:
        row = _track(args.run_dir, it, ls)
        rows.append(row)
        print(
            f"iterations {it} / ls {ls}: {row['falls']} falls, worst tracking error "
            f"{row['tracking_abs_error_max_mps']:.3f} m/s",
            flush=True,
        )
    ref = np.asarray(rows[0]["steady_velocity_mps"])
    ref_err = np.asarray(rows[0]["tracking_abs_error_per_command_mps"])
    for row in rows[1:]:
        # Changes over the commands walked without a fall in both settings.
        ok = ~(np.asarray(row["fell"]) | np.asarray(rows[0]["fell"]))
        v = np.asarray(row["steady_velocity_mps"])
        e = np.asarray(row["tracking_abs_error_per_command_mps"])
        row["compared_commands"] = int(ok.sum())
        if ok.any():
            row["steady_velocity_change_max_mps"] = float(np.max(np.abs(v - ref)[ok]))
            row["tracking_error_change_max_mps"] = float(np.max(np.abs(e - ref_err)[ok]))
    parts = [
        f"{r['iterations']}/{r['ls_iterations']}: falls {r['falls']}, worst "
        f"{r['tracking_abs_error_max_mps']:.3f} m/s"
        + (
            f" (velocity change up to {r['steady_velocity_change_max_mps']:.3f}, "
            f"per-command error change up to {r['tracking_error_change_max_mps']:.3f})"
            if "steady_velocity_change_max_mps" in r
            else ""
        )
        for r in rows
    ]
    line = f"policy {args.run_dir}, 21 tracking commands x 20 s in MJX; " + "; ".join(parts)
    path = write_results("solver_fidelity", {"run_dir": str(args.run_dir), "rows": rows}, line)
    print(line, f"\nwrote {path}")


if __name__ == "__main__":
    main()

"""Evaluate a trained policy: the paper's three results, in MJX and in C MuJoCo (sim-to-sim).

    python -m hzd_mjx.evaluate RUN_DIR [--engines mjx mujoco_full] [--quick] [--video]
                                       [--robustness] [--fail-fast]
    python -m hzd_mjx.evaluate --nominal OUT_DIR      # the untrained nominal gait

RUN_DIR holds `params.npz` and `config.json` (a training run or `experiments/<name>/`).
Engines: `mjx` is the MJX training model (feet-only contacts, 2 ms), stepped batched;
`mujoco_full` is C MuJoCo on the full-fidelity model (every link collision, PGS, 0.5 ms),
with the same jitted policy + controller (`walking_controller`) called every 0.5 ms.
The inputs are checked before anything is written. Writes RUN_DIR/evaluation.json and PNG
plots (and walk.mp4 / walk.gif with --video). `--robustness` adds, per engine, a
`robustness` object (command steps, observation latency, pushes of every direction and
duration: `evaluation.robustness`) and robustness_<engine>.png; with --quick it runs the
tiny `QUICK_ROBUSTNESS`. `--fail-fast` stops at the first engine whose speed-tracking test
already misses the acceptance (evaluation.json then says so under ``stopped``): a verdict
on a candidate that fails in minutes rather than the push sweep's quarter of an hour. The
library is `hzd_mjx.evaluation`.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

from hzd_mjx.evaluation import engines, protocol, robustness
from hzd_mjx.evaluation.inputs import EvalInputs, EvaluationInputError, load_inputs
from hzd_mjx.evaluation.metrics import acceptance, tracking_acceptance
from hzd_mjx.runs.runner import export_generation_params


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m hzd_mjx.evaluate",
        description=f"{__doc__}\nProtocols ({protocol.__name__}):\n{protocol.__doc__}",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("run_dir", type=Path, help="run directory (params.npz, config.json)")
    parser.add_argument(
        "--engines", nargs="+", default=list(engines.ENGINES), choices=engines.ENGINES
    )
    parser.add_argument("--quick", action="store_true", help="short protocol (smoke test)")
    parser.add_argument(
        "--robustness",
        action="store_true",
        help="also run the robustness tests (command steps, latency, pushes) per engine",
    )
    parser.add_argument(
        "--fail-fast",
        action="store_true",
        help="stop at the first engine whose speed-tracking test misses the acceptance (a "
        "verdict in minutes: its pushes, robustness and the engines after it are not run)",
    )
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
    return parser


def _load(args) -> EvalInputs:
    """The checked inputs of the command line (exporting --generation's policy first)."""
    if args.nominal:
        return load_inputs(None)
    if args.generation is not None:
        if not args.run_dir.is_dir():
            raise EvaluationInputError(f"run directory {args.run_dir} does not exist")
        args.params = export_generation_params(args.run_dir, args.generation)
        print(f"exported generation {args.generation} to {args.params}", flush=True)
    return load_inputs(args.run_dir, args.params)


def _training(inputs: EvalInputs, params_arg: Path | None) -> dict:
    """The summary's training fields: totals over every stage behind the file (a
    fine-tuned policy counts its pretraining)."""
    keys = ("train_wall_time_s", "train_device", "train_samples")
    if inputs.provenance is None:
        return dict.fromkeys(keys)
    out = {k: inputs.provenance[k] for k in keys}
    out["train_stages"] = inputs.provenance["stages"]
    if params_arg is not None:
        out["params_file"] = str(params_arg)
        if "generation" in inputs.params_meta:
            out["train_generation"] = inputs.params_meta["generation"]
    return out


def _report(summary: dict, names) -> None:
    for engine in names:
        r = summary[engine]
        if "stopped" in r:
            print(
                f"{engine}: falls {r['falls']}, worst tracking error "
                f"{r['tracking_abs_error_max_mps']:.3f} m/s; {r['stopped']}"
            )
            continue
        print(
            f"{engine}: falls {r['falls']}, "
            f"worst tracking error {r['tracking_abs_error_max_mps']:.3f} m/s, "
            f"push fwd/back/lat {r['push_forward_max_N']:g}/{r['push_backward_max_N']:g}/"
            f"{r['push_lateral_max_N']:g} N, symmetry {r['limit_cycle_symmetry_error']:.3f} rad"
        )


def _prefixed(engine: str):
    """A log function that names the engine (the robustness tests log without it)."""
    return lambda message: print(f"[{engine}] {message}", flush=True)


def main(argv=None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if args.generation is not None and (args.params is not None or args.nominal):
        parser.error("--generation cannot be combined with --params or --nominal")
    run_dir = args.run_dir
    out_dir = args.out_dir or (
        run_dir / f"gen{args.generation}" if args.generation is not None else run_dir
    )
    try:
        inputs = _load(args)
    except (FileNotFoundError, ValueError) as err:  # EvaluationInputError, CheckpointError
        print(f"error: {err}", file=sys.stderr)
        return 2
    out_dir.mkdir(parents=True, exist_ok=True)
    proto = protocol.QUICK if args.quick else protocol.Protocol()
    summary: dict = {"protocol": dataclasses.asdict(proto), **_training(inputs, args.params)}
    rproto = robustness.QUICK_ROBUSTNESS if args.quick else robustness.RobustnessProtocol()
    if args.robustness:
        summary["robustness_protocol"] = dataclasses.asdict(rproto)
    for engine in args.engines:
        res = protocol.evaluate_engine(
            engine, inputs.policy, proto, out_dir, lambda m: print(m, flush=True), args.fail_fast
        )
        if "stopped" in res:  # --fail-fast: this policy cannot pass; nothing more is run
            res["acceptance"] = tracking_acceptance(res)
            summary[engine] = res
            summary["stopped"] = f"{engine}: {res['stopped']}"
            break
        res["acceptance"] = acceptance(res)
        if args.robustness:
            res["robustness"] = robustness.evaluate_engine_robustness(
                engine, inputs.policy, rproto, out_dir, _prefixed(engine)
            )
        summary[engine] = res
    if args.video:
        try:
            summary["video"] = engines.render_video(inputs.policy, out_dir)
        except Exception as err:  # noqa: BLE001 - rendering needs a GL context
            summary["video"] = f"unavailable: {err}"
    (out_dir / "evaluation.json").write_text(json.dumps(summary, indent=2, default=float))
    _report(summary, [e for e in args.engines if e in summary])
    print(f"wrote {out_dir / 'evaluation.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

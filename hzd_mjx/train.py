"""Train an HZD walking policy for Cassie with Evolution Strategies.

    python -m hzd_mjx.train                          # preset "small": a CPU laptop, minutes
    python -m hzd_mjx.train --preset paper           # the GPU recipe: paper_stage1, paper_tracking
    python -m hzd_mjx.train --preset paper_stage1    # its first stage alone
    python -m hzd_mjx.train --set train.population_size=64 --set env.push.probability=0.5
    python -m hzd_mjx.train --resume runs/small-20261213-101500

A run directory holds config.json (the resolved config), metrics.jsonl, tensorboard/,
checkpoints/ (orbax, the last `train.keep_checkpoints`), params.npz (the final 5069
parameters, portable), training_curve.png and summary.json.
"""

from __future__ import annotations

import argparse
import ast
import json
import sys
import time
from datetime import datetime
from pathlib import Path

import jax
import ml_collections
import numpy as np

from hzd_mjx.cassie import env as env_lib
from hzd_mjx.checkpoint import save_params_portable
from hzd_mjx.es import train as es_train
from hzd_mjx.run_logging import meets_tracking

#: Named overrides of `default_config()`; flat dotted keys.
PRESETS: dict[str, dict] = {
    "small": {
        "train.population_size": 16,
        "train.num_generations": 10,
        "train.episode_length_ticks": 100,
        "train.eval_every": 5,
        "train.eval_episode_length_ticks": 100,
        "train.checkpoint_every": 5,
        "env.command.resample_times_s": (),
    },
    # Stage 1 of the `paper` recipe.
    "paper_stage1": {
        "train.population_size": 1024,
        "train.episodes_per_member": 2,
        "train.num_generations": 210,
        "train.episode_length_ticks": 150,
        "train.sigma": 0.02,
        "train.learning_rate": 0.01,
        # Every 20 generations: the 21 commands of the evaluation's tracking grid, 12 s
        # each, steady-state error over the last 6 s (eval/meets_tracking = time-to-walk).
        "train.eval_every": 20,
        "train.eval_episode_length_ticks": 600,
        "train.eval_commands": tuple(
            (vx, vy) for vx in (-0.5, -0.25, 0.0, 0.25, 0.5, 0.75, 1.0) for vy in (-0.3, 0.0, 0.3)
        ),
        "train.checkpoint_every": 5,
        # Every checkpoint of the run kept (about 60 kB each), so any generation's policy
        # can be evaluated afterwards, e.g. the first one that passes in both models.
        "train.keep_checkpoints": 100,
        "env.command.resample_times_s": (1.5,),
        "train.domain_randomization": True,
        # Each antithetic pair on its own two episodes: 512 command / randomisation draws a
        # generation instead of 2 (with one draw a generation, the in-training tracking
        # error wandered between 0.15 and 0.28 m/s from generation 40 to 142).
        "train.episode_keys": "pair",
    },
}
#: Stage 2 of the `paper` recipe: fine-tune a `paper_stage1` policy (--init-params) for
#: steady-state tracking. After 209 generations of stage 1 (946 s on an H200) the worst
#: in-training error sat at 0.13-0.20 m/s; with 5 s episodes, one command change at 2.5 s
#: and a velocity kernel of 0.12 m/s instead of 0.25 (an error of 0.1 m/s now costs half the
#: term, not a seventh), all 21 commands were within 0.1 m/s after 20 more generations.
PRESETS["paper_tracking"] = {
    **PRESETS["paper_stage1"],
    "train.num_generations": 60,
    "train.episode_length_ticks": 250,
    "env.command.resample_times_s": (2.5,),
    "env.reward.velocity_sigma_mps": 0.12,
}
#: One stage aimed at time-to-walk on one GPU (benchmarks/time_to_walk.py): the tracking
#: stage's sharper velocity kernel and longer, once-switched command episodes from the start,
#: a population of 4096 (on one H100 a generation costs about 1.3 x that of 1024 for 4 x the
#: episodes: the rollout is latency-bound below a few thousand members), and an evaluation
#: every 10 generations whose checkpoints are all kept as candidates.
PRESETS["fast"] = {
    **PRESETS["paper_stage1"],
    "train.population_size": 4096,
    "train.episodes_per_member": 1,
    "train.num_generations": 300,
    "train.episode_length_ticks": 200,
    "env.command.resample_times_s": (2.0,),
    "env.reward.velocity_sigma_mps": 0.15,
    "train.eval_every": 10,
    "train.eval_episode_length_ticks": 500,
    "train.checkpoint_every": 10,
}
#: Presets that only make sense from a trained policy.
FINE_TUNING_PRESETS = ("paper_tracking",)
#: Presets run one after another (`hzd_mjx.recipe`), each fine-tuning the last one's policy.
RECIPES: dict[str, tuple[str, ...]] = {"paper": ("paper_stage1", "paper_tracking")}
DEFAULT_PRESET = "small"
#: Keys that may change on --resume (they do not alter what has been computed so far).
RESUMABLE_KEYS = ("train.num_generations", "train.max_wall_time_s")


def default_config() -> ml_collections.ConfigDict:
    cfg = ml_collections.ConfigDict()
    cfg.env = env_lib.default_config()
    cfg.train = es_train.default_config()
    cfg.lock()
    return cfg


def _flat_keys(cfg: ml_collections.ConfigDict, prefix: str = "") -> list[str]:
    keys = []
    for k, v in cfg.items():
        if isinstance(v, ml_collections.ConfigDict):
            keys += _flat_keys(v, f"{prefix}{k}.")
        else:
            keys.append(f"{prefix}{k}")
    return keys


def parse_value(text: str):
    """`--set` values are Python literals (numbers, tuples, strings); bare words are strings."""
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError):
        return text


def apply_overrides(cfg: ml_collections.ConfigDict, overrides: dict) -> None:
    valid = _flat_keys(cfg)
    for key, value in overrides.items():
        if key not in valid:
            raise KeyError(
                f"unknown config key {key!r}; valid keys are:\n  " + "\n  ".join(sorted(valid))
            )
        node = cfg
        *parents, leaf = key.split(".")
        for p in parents:
            node = node[p]
        old = node[leaf]
        if isinstance(old, tuple) and not isinstance(value, tuple):
            value = (value,) if not isinstance(value, list) else tuple(value)
        if isinstance(old, float) and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        try:
            node[leaf] = value
        except TypeError as err:
            raise TypeError(f"bad value for {key}: {err}") from err


def build_config(preset: str, sets: list[str]) -> ml_collections.ConfigDict:
    if preset in RECIPES:
        raise KeyError(f"{preset!r} is a recipe of presets {RECIPES[preset]}, not one config")
    if preset not in PRESETS:
        raise KeyError(
            f"unknown preset {preset!r}; choose one of {sorted(PRESETS) + sorted(RECIPES)}"
        )
    cfg = default_config()
    apply_overrides(cfg, PRESETS[preset])
    apply_overrides(cfg, parse_sets(sets))
    return cfg


def parse_sets(sets: list[str]) -> dict:
    out = {}
    for item in sets:
        if "=" not in item:
            raise ValueError(f"--set expects KEY=VALUE, got {item!r}")
        key, value = item.split("=", 1)
        out[key.strip()] = parse_value(value.strip())
    return out


#: Keys added after runs were already checkpointed, with the value that means what the
#: code did before the key existed: left out of the fingerprint at that value, so an older
#: run still resumes.
ADDED_KEYS_OLD_BEHAVIOUR = {"train.episode_keys": "generation", "train.init_params": ""}


def _fingerprinted(cfg_dict: dict) -> dict:
    """The part of the config that must match for a resume."""
    out = json.loads(json.dumps(cfg_dict))
    for key in RESUMABLE_KEYS:
        section, leaf = key.split(".")
        out[section].pop(leaf, None)
    for key, old in ADDED_KEYS_OLD_BEHAVIOUR.items():
        section, leaf = key.split(".")
        if out[section].get(leaf) == old:
            out[section].pop(leaf)
    return out


def device_description() -> str:
    dev = jax.devices()[0]
    return f"{dev.platform}:{getattr(dev, 'device_kind', dev.platform)} x{jax.device_count()}"


def auto_chunk_size(cfg: ml_collections.ConfigDict) -> None:
    """On CPU, evaluate big populations in chunks of 32 (wide vmaps have hung XLA:CPU)."""
    if int(cfg.train.chunk_size) == 0 and jax.default_backend() == "cpu":
        n = int(cfg.train.population_size) * int(cfg.train.episodes_per_member)
        if n > 32 and n % 32 == 0:
            cfg.train.chunk_size = 32


def run(cfg: ml_collections.ConfigDict, run_dir: Path, resume: bool = False, quiet=False) -> dict:
    """Train with `cfg` into `run_dir`; returns the summary written to summary.json."""
    from hzd_mjx import plots
    from hzd_mjx.run_logging import MetricsWriter, format_progress

    primary = jax.process_index() == 0  # in multi-host runs only process 0 writes files
    run_dir.mkdir(parents=True, exist_ok=True)
    cfg_dict = cfg.to_dict()
    if primary:
        (run_dir / "config.json").write_text(json.dumps(cfg_dict, indent=2))
    environment = env_lib.CassieWalk(cfg.env)
    total = int(cfg.train.num_generations)
    writer = None

    def progress(gen: int, metrics: dict) -> None:
        if writer is not None:
            writer.write(gen, metrics)
        if not quiet and primary:
            print(format_progress(gen, total, metrics), flush=True)

    history_start = []
    if resume:
        from hzd_mjx.checkpoint import CheckpointManager

        manager = CheckpointManager(run_dir / "checkpoints")
        step = manager.latest_step()
        if step is not None:
            history_start = manager.read_metadata(step).get("history", [])
    writer = MetricsWriter(run_dir, history_start) if primary else None
    if not quiet:
        print(
            f"hzd_mjx: {device_description()}, population {cfg.train.population_size}, "
            f"{cfg.train.episode_length_ticks} ticks x {environment.n_substeps} substeps, "
            f"{total} generations -> {run_dir}",
            flush=True,
        )
    pretraining = None
    if str(cfg.train.init_params):
        from hzd_mjx.lineage import params_provenance

        # Read before training: what trained the starting policy (for total time-to-walk).
        pretraining = params_provenance(cfg.train.init_params)
    t0 = time.perf_counter()
    try:
        make_policy, params, history = es_train.train(
            environment,
            cfg.train,
            run_dir=run_dir,
            resume=resume,
            progress_fn=progress,
            full_config=_fingerprinted(cfg_dict),
        )
    finally:
        if writer is not None:
            writer.close()
    wall = time.perf_counter() - t0
    done = int(history[-1]["generation"]) if history else 0
    if not primary:
        return {"train_wall_time_s": wall, "generations": done}
    save_params_portable(
        run_dir / "params.npz",
        np.asarray(params.addressable_data(0)),
        {"config": cfg_dict, "generation": done, "num_params": int(params.shape[0])},
    )
    plots.training_curve(history, run_dir / "training_curve.png")
    plots.tracking_progress(
        _stage_histories(pretraining) + [(run_dir.name, history)],
        float(cfg.train.tracking_tolerance_mps),
        run_dir / "tracking_progress.png",
    )
    last = history[-1] if history else {}
    summary = {
        "train_wall_time_s": last.get("training/walltime_s", wall),
        "train_device": device_description(),
        "train_processes": jax.process_count(),
        "train_samples": last.get("training/env_steps", 0.0),
        "generations": done,
        "final_fitness_mean": last.get("es/fitness_mean"),
        "final_eval_reward": next(
            (h["eval/episode_reward"] for h in reversed(history) if "eval/episode_reward" in h),
            None,
        ),
        "first_meets_tracking": first_meeting(history),
        "jax": jax.__version__,
        "date": datetime.now().isoformat(timespec="seconds"),
    }
    if pretraining is not None:
        add_pretraining(summary, pretraining)
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary


def _stage_histories(pretraining: dict | None) -> list[tuple[str, list[dict]]]:
    """The metrics of the earlier stages up to the generation each handed on (those whose
    run directory is still readable)."""
    from hzd_mjx.run_logging import read_metrics

    out = []
    for stage in (pretraining or {}).get("stages", []):
        try:
            rows = read_metrics(stage["run_dir"])
        except (FileNotFoundError, ValueError):
            continue
        last = stage.get("generation")
        out.append(
            (
                Path(stage["run_dir"]).name,
                [r for r in rows if last is None or r["generation"] <= last],
            )
        )
    return out


def add_pretraining(summary: dict, pretraining: dict) -> None:
    """Adds to a fine-tuning run's summary what trained its starting policy
    (`lineage.params_provenance`) and the totals over all stages: ``total_train_wall_time_s``,
    ``total_train_samples`` and, in ``first_meets_tracking``, ``total_walltime_s`` and
    ``total_env_steps`` (None where an earlier stage is unknown)."""
    summary["pretraining"] = pretraining

    def plus(earlier, this):
        return None if earlier is None or this is None else float(earlier + this)

    summary["total_train_wall_time_s"] = plus(
        pretraining["train_wall_time_s"], summary["train_wall_time_s"]
    )
    summary["total_train_samples"] = plus(pretraining["train_samples"], summary["train_samples"])
    first = summary.get("first_meets_tracking")
    if first is not None:
        first["total_walltime_s"] = plus(pretraining["train_wall_time_s"], first["walltime_s"])
        first["total_env_steps"] = plus(pretraining["train_samples"], first["env_steps"])


def first_meeting(history: list[dict]) -> dict | None:
    """Generation, wall time (s) and physics steps of the first evaluation with
    ``eval/meets_tracking`` (None if none did): the time-to-walk of a run."""
    for h in history:
        if meets_tracking(h):
            return {
                "generation": int(h["generation"]),
                "walltime_s": h["training/walltime_s"],
                "env_steps": h["training/env_steps"],
                "tracking_error_max_mps": h["eval/tracking_error_max_mps"],
            }
    return None


def make_parser() -> argparse.ArgumentParser:
    keys = "\n  ".join(f"{k} = {v!r}" for k, v in _flat_items(default_config()))
    presets = "\n".join(f"  {name}: {over}" for name, over in PRESETS.items())
    presets += "".join(f"\n  {name}: the stages {stages}" for name, stages in RECIPES.items())
    parser = argparse.ArgumentParser(
        prog="python -m hzd_mjx.train",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=f"presets (overrides of the defaults):\n{presets}\n\nconfig keys for --set "
        f"(defaults before the preset):\n  {keys}",
    )
    parser.add_argument(
        "--preset",
        default=DEFAULT_PRESET,
        help=f"named settings, one of {sorted(PRESETS)}, or a recipe of them run in stages, "
        f"one of {sorted(RECIPES)} (default {DEFAULT_PRESET})",
    )
    parser.add_argument(
        "--set",
        dest="sets",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override one config key (repeatable), e.g. --set train.population_size=64",
    )
    parser.add_argument(
        "--run-dir", type=Path, help="where to write the run (default runs/<preset>-<time>)"
    )
    parser.add_argument(
        "--resume",
        type=Path,
        metavar="RUN_DIR",
        help="continue the run in RUN_DIR from its latest checkpoint, with its own config "
        f"(only {', '.join(RESUMABLE_KEYS)} may be changed with --set)",
    )
    parser.add_argument(
        "--init-params",
        type=Path,
        metavar="PARAMS_NPZ",
        help="start ES from this policy (a run's or experiment's params.npz) instead of the "
        "nominal gait; the same as --set train.init_params=PATH",
    )
    parser.add_argument(
        "--print-config", action="store_true", help="print the resolved config and exit"
    )
    parser.add_argument("--quiet", action="store_true", help="no per-generation progress lines")
    parser.add_argument(
        "--coordinator",
        metavar="HOST:PORT",
        help="multi-host training: address of process 0 (or $HZD_MJX_COORDINATOR); every host "
        "runs the same command with its own --process-id",
    )
    parser.add_argument("--num-processes", type=int, help="multi-host: number of processes")
    parser.add_argument("--process-id", type=int, help="multi-host: this process's index")
    return parser


def load_run_config(run_dir: Path) -> ml_collections.ConfigDict:
    """The resolved config of a run directory (its config.json over today's defaults)."""
    path = Path(run_dir) / "config.json"
    if not path.is_file():
        raise FileNotFoundError(f"{path} not found (is {run_dir} a run directory?)")
    cfg = default_config()
    stored = json.loads(path.read_text())
    apply_overrides(cfg, dict(_flat_items(ml_collections.ConfigDict(stored))))
    return cfg


def _flat_items(cfg, prefix=""):
    for k, v in cfg.items():
        if isinstance(v, ml_collections.ConfigDict):
            yield from _flat_items(v, f"{prefix}{k}.")
        else:
            yield f"{prefix}{k}", v


def _recipe_stages(name: str, sets: list[str]) -> list[tuple[str, ml_collections.ConfigDict]]:
    """The resolved, validated config of every stage of recipe `name` under `sets`."""
    stages = []
    for stage in RECIPES[name]:
        cfg = build_config(stage, sets)
        auto_chunk_size(cfg)
        env_lib.validate_config(cfg.env)
        es_train.validate_config(cfg.train)
        stages.append((stage, cfg))
    return stages


def _resumable_sets(sets: list[str], whose: str) -> dict:
    """The `--set` overrides of a --resume, which may only touch `RESUMABLE_KEYS`."""
    parsed = parse_sets(sets)
    bad = sorted(set(parsed) - set(RESUMABLE_KEYS))
    if bad:
        raise ValueError(
            f"--resume keeps the {whose} config; cannot change {bad} (only {list(RESUMABLE_KEYS)})"
        )
    return parsed


def _main_recipe(args) -> int:
    """`--preset <recipe>` (new or continued) and `--resume <recipe run>`."""
    from hzd_mjx.recipe import RECIPE_FILE, run_recipe

    if args.init_params is not None:
        raise ValueError("a recipe starts from the nominal gait; --init-params is for presets")
    if args.resume is not None:
        stored = json.loads((args.resume / RECIPE_FILE).read_text())
        _resumable_sets(args.sets, "recipe's")
        name, sets, run_dir = stored["recipe"], stored["sets"] + list(args.sets), args.resume
    else:
        name, sets = args.preset, list(args.sets)
        run_dir = args.run_dir or Path("runs") / (
            f"{name}-{datetime.now().strftime('%Y%m%d-%H%M%S')}"
        )
    if name not in RECIPES:
        raise KeyError(f"{run_dir / RECIPE_FILE} names unknown recipe {name!r}")
    stages = _recipe_stages(name, sets)
    if args.print_config:
        print(json.dumps({stage: cfg.to_dict() for stage, cfg in stages}, indent=2))
        return 0
    summary = run_recipe(name, stages, run_dir, sets, quiet=args.quiet)
    if summary is None:
        print(
            f"stopped by train.max_wall_time_s; continue with --resume {run_dir}", file=sys.stderr
        )
        return 0
    print(
        f"recipe {name} done: {summary.get('total_train_wall_time_s', 0.0):.1f} s of training "
        f"over {len(stages)} stages on {summary['train_device']}, final eval return "
        f"{summary['final_eval_reward']}, parameters in {run_dir / 'params.npz'}"
    )
    return 0


def main(argv: list[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    from hzd_mjx.es.distributed import initialize_distributed

    initialize_distributed(args.coordinator, args.num_processes, args.process_id)
    try:
        from hzd_mjx.recipe import RECIPE_FILE

        if args.preset in RECIPES or (
            args.resume is not None and (args.resume / RECIPE_FILE).is_file()
        ):
            return _main_recipe(args)
        if args.run_dir is not None and (args.run_dir / RECIPE_FILE).is_file():
            raise ValueError(f"{args.run_dir} holds a recipe run; continue it with --resume")
        if args.resume is not None:
            if args.init_params is not None:
                raise ValueError("--init-params starts a new run; --resume keeps its own start")
            cfg = load_run_config(args.resume)
            apply_overrides(cfg, _resumable_sets(args.sets, "run's"))
            run_dir = args.resume
        else:
            sets = list(args.sets)
            if args.init_params is not None:
                sets.append(f"train.init_params={args.init_params}")
            cfg = build_config(args.preset, sets)
            if args.preset in FINE_TUNING_PRESETS and not str(cfg.train.init_params):
                raise ValueError(
                    f"preset {args.preset!r} fine-tunes a trained policy: give --init-params "
                    "RUN_DIR/params.npz (e.g. of a --preset paper_stage1 run)"
                )
            run_dir = args.run_dir or Path("runs") / (
                f"{args.preset}-{datetime.now().strftime('%Y%m%d-%H%M%S')}"
            )
        auto_chunk_size(cfg)
        env_lib.validate_config(cfg.env)
        es_train.validate_config(cfg.train)
        if args.print_config:
            print(json.dumps(cfg.to_dict(), indent=2))
            return 0
        summary = run(cfg, run_dir, resume=args.resume is not None, quiet=args.quiet)
    except (KeyError, ValueError, TypeError, FileNotFoundError) as err:
        msg = err.args[0] if isinstance(err, KeyError) and err.args else err
        print(f"error: {msg}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted: the last checkpoint is kept; continue with --resume", file=sys.stderr)
        return 130
    print(
        f"done in {summary['train_wall_time_s']:.1f} s on {summary['train_device']}: "
        f"final eval return {summary['final_eval_reward']}, parameters in {run_dir / 'params.npz'}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())

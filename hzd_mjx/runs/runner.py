"""One training run in a run directory: checked first, then trained, checkpointed, recorded.

    summary = run(build_config("small", []), Path("runs/small"))
    summary = run(load_run_config("runs/small"), Path("runs/small"), resume=True)

A run directory holds config.json (the resolved config), metrics.jsonl, tensorboard/,
checkpoints/ (orbax, the last `train.keep_checkpoints`), params.npz (the final parameters,
portable), params_first_tracking.npz (the first that met the tracking bar), the plots
and summary.json.

What a run guarantees: everything it can check (config values, the parameter file it
starts from and its lineage, the checkpoint it resumes) is checked before it writes
anything (`prepare`); a new run refuses a directory that already holds one; a
generation counts once its metrics row, and so its checkpoint, hold it: after an
interrupt (Ctrl-C, a kill, a wall-time budget) the resumed run's metrics.jsonl holds
generations 1..N once each and its parameters are those of an uninterrupted run.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from collections.abc import Callable
from datetime import datetime
from pathlib import Path
from typing import Any

import jax
import ml_collections
import numpy as np

from hzd_mjx.cassie import env as env_lib
from hzd_mjx.cassie import randomize, tracking
from hzd_mjx.es import train as es_train
from hzd_mjx.es.distributed import host_copy
from hzd_mjx.es.pace import Pace, evaluations_left, should_evaluate, timing_metrics, to_host
from hzd_mjx.runs import lineage, plots, records
from hzd_mjx.runs.checkpoint import CheckpointError, CheckpointManager
from hzd_mjx.runs.config import device_description
from hzd_mjx.runs.fingerprint import config_fingerprint, fingerprinted
from hzd_mjx.runs.portable import load_params_portable, save_params_portable
from hzd_mjx.runs.validation import validate_run_config

FIRST_TRACKING_PARAMS = "params_first_tracking.npz"


class RunDirError(ValueError):
    """A run directory that cannot be used as asked (used by another run, or nothing to
    resume); nothing in it was changed."""


@dataclasses.dataclass
class Prepared:
    """A run checked and ready: nothing in its directory has been written yet."""

    cfg: ml_collections.ConfigDict
    run_dir: Path
    trainer: Any  # es.train.ESTrainer
    ts: Any  # TrainState, replicated on the trainer's mesh
    history: list[dict]
    manager: CheckpointManager
    stored_config: dict
    pretraining: dict | None
    n_substeps: int


def _trained(run_dir: Path) -> list[str]:
    """What in `run_dir` a run has trained (empty for a run stopped before its first
    generation, whose config.json and empty metrics.jsonl hold nothing to lose)."""
    found = [name for name in ("params.npz", "summary.json") if (run_dir / name).exists()]
    ckpt = run_dir / "checkpoints"
    if ckpt.is_dir() and any(ckpt.iterdir()):
        found.append("checkpoints/")
    metrics = run_dir / "metrics.jsonl"
    if metrics.is_file() and metrics.stat().st_size > 0:
        found.append("metrics.jsonl")
    return found


def check_new_run_dir(run_dir: Path) -> None:
    """Raises RunDirError if `run_dir` already holds a run (or a recipe)."""
    used = _trained(run_dir) + (["recipe.json"] if (run_dir / "recipe.json").exists() else [])
    if used:
        raise RunDirError(
            f"{run_dir} already holds a run ({', '.join(used)}); continue it with --resume "
            f"{run_dir}, or start a new run with another --run-dir (or after deleting {run_dir})"
        )


def _restore(manager, target, stored_config, run_dir: Path) -> tuple[Any, list[dict]]:
    """The newest intact checkpoint (state, history); a corrupt newer one is reported."""
    if manager.latest_step() is None:
        raise RunDirError(
            f"--resume: no checkpoint in {manager.directory} (the run stopped before its "
            f"first checkpoint); start it again with another --run-dir or after deleting {run_dir}"
        )
    state, meta = manager.restore(
        target=target,
        expected_fingerprint=config_fingerprint(stored_config),
        expected_config=stored_config,
        allow_fallback=True,
    )
    if manager.last_skipped_steps:
        steps = ", ".join(str(s) for s in manager.last_skipped_steps)
        print(
            f"warning: checkpoint step {steps} in {manager.directory} is corrupt or unreadable; "
            f"resuming from step {int(state.generation)}, the newest intact one",
            file=sys.stderr,
        )
    history = [h for h in meta.get("history", []) if h["generation"] <= int(state.generation)]
    return state, history


def prepare(cfg: ml_collections.ConfigDict, run_dir: Path, resume: bool = False) -> Prepared:
    """Checks everything a run can check and builds its trainer and state, writing nothing.

    Raises:
      ValueError: a bad config value (all of them named), a used run directory
        (`RunDirError`), an unusable parameter file, checkpoint or lineage
        (`CheckpointError` is a ValueError).
    """
    run_dir = Path(run_dir)
    validate_run_config(cfg)
    if not resume:
        check_new_run_dir(run_dir)
    init_params, pretraining = None, None
    if str(cfg.train.init_params):
        # Read before training: what trained the starting policy (for total time-to-walk).
        init_params, _ = load_params_portable(cfg.train.init_params)
        pretraining = lineage.params_provenance(cfg.train.init_params)
    environment = env_lib.CassieWalk(cfg.env)
    randomization_fn = None
    if bool(cfg.env.randomize.enabled):
        randomization_fn = randomize.make_randomization_fn(cfg.env.randomize)
    trainer = es_train.make_trainer(
        environment,
        cfg.train,
        randomization_fn=randomization_fn,
        make_eval_fn=tracking.make_tracking_eval_fn,
        init_params=init_params,
    )
    ts = trainer.init()
    stored_config = fingerprinted(cfg.to_dict())
    manager = CheckpointManager(
        run_dir / "checkpoints", max_to_keep=int(cfg.train.keep_checkpoints)
    )
    history: list[dict] = []
    if resume:
        if not (run_dir / "config.json").is_file():
            raise RunDirError(f"--resume: {run_dir} holds no run (no config.json)")
        restored, history = _restore(manager, host_copy(ts), stored_config, run_dir)
        ts = trainer.replicate(restored)
    return Prepared(
        cfg, run_dir, trainer, ts, history, manager, stored_config, pretraining,
        int(environment.n_substeps),
    )  # fmt: skip


def run(
    cfg: ml_collections.ConfigDict,
    run_dir: Path,
    resume: bool = False,
    quiet: bool = False,
    progress_fn: Callable[[int, dict], None] | None = None,
) -> dict:
    """Trains with `cfg` into `run_dir` (a new one, or `resume` its latest checkpoint).

    `progress_fn(generation, metrics)` is called after each generation has been recorded.
    Returns the summary written to summary.json; its ``stopped_by`` is
    ``"train.num_generations"`` or ``"train.max_wall_time_s"``. A KeyboardInterrupt is
    re-raised after the last recorded generation has been checkpointed.
    """
    p = prepare(cfg, run_dir, resume)
    primary = jax.process_index() == 0  # in multi-host runs only process 0 writes files
    writer = None
    if primary:
        run_dir.mkdir(parents=True, exist_ok=True)
        (run_dir / "config.json").write_text(json.dumps(cfg.to_dict(), indent=2))
        writer = records.MetricsWriter(run_dir, p.history)
    total = int(cfg.train.num_generations)
    if not quiet and primary:
        print(
            f"hzd_mjx: {device_description()}, population {cfg.train.population_size}, "
            f"{cfg.train.episode_length_ticks} ticks x {p.n_substeps} substeps, "
            f"{total} generations -> {run_dir}",
            flush=True,
        )

    episodes = len(cfg.train.eval_commands)

    def progress(gen: int, metrics: dict) -> None:
        if not quiet and primary:
            print(records.format_progress(gen, total, metrics, episodes), flush=True)
        if progress_fn is not None:
            progress_fn(gen, metrics)

    t0 = time.perf_counter()
    try:
        host_ts, history, out_of_time = _loop(p, writer, progress)
    finally:
        if writer is not None:
            writer.close()
        p.manager.close()
    wall = time.perf_counter() - t0
    done = int(host_ts.generation)
    if not primary:
        return {"train_wall_time_s": wall, "generations": done}
    return _finish(p, host_ts, history, wall, out_of_time)


def _meta(p: Prepared, history: list[dict], generation: int) -> dict:
    return {
        "config": p.stored_config,
        "config_fingerprint": config_fingerprint(p.stored_config),
        "history": [h for h in history if h["generation"] <= generation],
    }


def _save_checkpoint(p: Prepared, generation: int, host_ts, history: list[dict]) -> None:
    """Save (primary process only), but never let a failing write (full disk, storage error)
    kill the training: the previous checkpoints stay valid and the error goes to stderr."""
    if jax.process_index() != 0:
        return
    try:
        p.manager.save(generation, host_ts, _meta(p, history, generation), overwrite=True)
    except Exception as err:  # noqa: BLE001 - reported, training goes on
        print(f"warning: checkpoint at generation {generation} failed: {err}", file=sys.stderr)


def _generation(p: Prepared, ts, gen: int, t_start: float, walltime_before: float):
    """Runs generation `gen` (1-based): (ts, its metrics row, out of time)."""
    cfg = p.cfg.train
    t0 = time.perf_counter()
    ts, metrics = p.trainer.generation(ts)
    metrics = to_host(metrics)
    now = time.perf_counter()
    total = int(cfg.num_generations)
    metrics |= timing_metrics(
        gen, now - t0, walltime_before + now - t_start, p.trainer.steps_per_generation, total
    )
    out_of_time = 0 < float(cfg.max_wall_time_s) <= now - t_start
    last = gen == total or out_of_time
    if p.trainer.evaluate is not None and should_evaluate(cfg, gen, last):
        metrics |= to_host(p.trainer.evaluate(ts.es_state.mean, gen))
    return ts, metrics, out_of_time


def _start_up_phases(generation) -> dict[str, float]:
    """``timing/lower_s`` and ``timing/compile_s`` of a generation function compiled ahead
    at its first call (`compile_ahead.compile_first_call`); nothing for a plain jit."""
    phases = getattr(generation, "phases_s", None) or {}
    return {f"timing/{name}": float(seconds) for name, seconds in phases.items()}


def _add_eta(metrics: dict, pace, seconds: float, cfg, gen: int) -> None:
    """``training/eta_s`` from the pace after compilation (absent until it is known);
    `seconds`: generation `gen` with its evaluation, if it had one."""
    generation_s = metrics["training/generation_time_s"]
    evaluated = "eval/episode_reward" in metrics
    pace.add(generation_s, seconds - generation_s if evaluated else None)
    total = int(cfg.num_generations)
    eta = pace.eta_s(total - gen, evaluations_left(cfg, gen, total))
    if eta is not None:
        metrics["training/eta_s"] = eta


def _loop(p: Prepared, writer, progress) -> tuple[Any, list[dict], bool]:
    """The host loop. A generation counts once `done` holds it (its host state and row);
    an interrupt before that discards it, and the handler checkpoints `done`."""
    cfg = p.cfg.train
    ts, history = p.ts, list(p.history)
    done = (int(ts.generation), host_copy(ts))
    saved = done[0]
    walltime_before = float(history[-1].get("training/walltime_s", 0.0)) if history else 0.0
    t_start = time.perf_counter()
    out_of_time, pace, total = False, Pace(), int(cfg.num_generations)
    first = done[0] + 1  # this process's first generation: the one that compiled
    try:
        for gen in range(first, total + 1):
            t_gen = time.perf_counter()
            ts, metrics, out_of_time = _generation(p, ts, gen, t_start, walltime_before)
            if gen == first:
                metrics |= _start_up_phases(p.trainer.generation)
            _add_eta(metrics, pace, time.perf_counter() - t_gen, cfg, gen)
            host_ts = host_copy(ts)
            if records.meets_tracking(metrics):
                _save_first_tracking_params(p.run_dir, host_ts.es_state.mean, metrics)
            history.append(metrics)
            done = (gen, host_ts)
            if writer is not None:
                writer.write(gen, metrics)
            if gen % int(cfg.checkpoint_every) == 0 or gen == total or out_of_time:
                _save_checkpoint(p, gen, host_ts, history)
                saved = gen
            progress(gen, metrics)
            if out_of_time:
                break
    except KeyboardInterrupt:
        history = [h for h in history if h["generation"] <= done[0]]
        if done[0] > saved:
            _save_checkpoint(p, done[0], done[1], history)
        if writer is not None:
            writer.rewrite(history)
        raise
    return done[1], history, out_of_time


def _finish(p: Prepared, host_ts, history: list[dict], wall: float, out_of_time: bool) -> dict:
    """params.npz, the plots and summary.json of a run that stopped by itself."""
    cfg, run_dir = p.cfg, p.run_dir
    done = int(host_ts.generation)
    mean = np.asarray(host_ts.es_state.mean)
    save_params_portable(
        run_dir / "params.npz",
        mean,
        {"config": cfg.to_dict(), "generation": done, "num_params": int(mean.shape[0])},
    )
    plots.training_curve(history, run_dir / "training_curve.png")
    plots.tracking_progress(
        lineage.stage_histories(p.pretraining) + [(run_dir.name, history)],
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
        "stopped_by": "train.max_wall_time_s"
        if out_of_time and done < int(cfg.train.num_generations)
        else "train.num_generations",
        "final_fitness_mean": last.get("es/fitness_mean"),
        "final_eval_reward": next(
            (h["eval/episode_reward"] for h in reversed(history) if "eval/episode_reward" in h),
            None,
        ),
        "first_meets_tracking": records.first_meeting(history),
        "jax": jax.__version__,
        "date": datetime.now().isoformat(timespec="seconds"),
    }
    if p.pretraining is not None:
        lineage.add_pretraining(summary, p.pretraining)
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary


_TIMING_KEYS = ("generation", "training/walltime_s", "training/env_steps")


def _params_meta(metrics: dict, num_params: int) -> dict:
    """The metadata of a parameter snapshot: generation, walltime_s (s), env_steps."""
    return {k.split("/")[-1]: metrics.get(k) for k in _TIMING_KEYS} | {"num_params": num_params}


def _save_first_tracking_params(run_dir: Path, mean, metrics: dict) -> None:
    """Keep the parameters of the first evaluation that met the tracking acceptance
    (`FIRST_TRACKING_PARAMS`, portable), so time-to-walk can be checked with the full
    protocol later; later successes do not overwrite it."""
    path = run_dir / FIRST_TRACKING_PARAMS
    if jax.process_index() != 0 or path.exists():
        return
    save_params_portable(path, np.asarray(mean), _params_meta(metrics, int(mean.shape[0])))


def export_generation_params(run_dir: str | Path, generation: int) -> Path:
    """Writes the ES mean of the checkpoint at `generation` as a portable parameter file,
    ``RUN_DIR/params_gen<generation>.npz``, with that generation's wall time and samples (so
    `hzd_mjx.evaluate` and `hzd_mjx.runs.lineage` can judge and time any kept generation).

    Raises:
      CheckpointError: no checkpoint at that generation (the error lists the kept ones), or
        an unreadable one.
    """
    run_dir = Path(run_dir)
    with CheckpointManager(run_dir / "checkpoints", max_to_keep=None) as manager:
        state, meta = manager.restore(int(generation))
    try:
        mean = np.asarray(state["es_state"]["mean"])
    except (KeyError, TypeError) as err:
        raise CheckpointError(
            f"checkpoint {generation} in {run_dir} holds no ES state (es_state.mean)"
        ) from err
    row = next(
        (h for h in meta.get("history", []) if h.get("generation") == int(generation)),
        {"generation": int(generation)},
    )
    path = run_dir / f"params_gen{int(generation)}.npz"
    return save_params_portable(path, mean, _params_meta(row, int(mean.shape[0])))

"""Training recipes: presets run one after another, each stage fine-tuning the last one's policy.

``python -m hzd_mjx.train --preset paper`` is the recipe of presets
``("paper_stage1", "paper_tracking")``.
A recipe run directory holds ``recipe.json`` (the recipe and its ``--set`` overrides), one
ordinary run directory per stage (``<run>/<stage preset>/``), and, once the last stage is
done, that stage's ``params.npz``, ``config.json``, ``summary.json`` (with the totals over
all stages, see `hzd_mjx.runs.lineage.add_pretraining`) and ``tracking_progress.png``
copied to the top, so ``python -m hzd_mjx.evaluate <run>`` evaluates the final policy.

Running the recipe again on the same directory, or ``--resume <run>``, continues it: a
finished stage is kept, an interrupted one resumes from its last checkpoint, and the
stages after it follow. A started stage continues with its own ``config.json``.
"""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path

import ml_collections

from hzd_mjx.runs.checkpoint import CheckpointManager
from hzd_mjx.runs.config import load_run_config, override
from hzd_mjx.runs.fingerprint import RESUMABLE_KEYS
from hzd_mjx.runs.overrides import parse_sets
from hzd_mjx.runs.runner import run

RECIPE_FILE = "recipe.json"
#: The files of the last stage that are copied to the top of the recipe's run directory.
FINAL_FILES = ("params.npz", "config.json", "summary.json", "tracking_progress.png")


def _finished(stage_dir: Path, cfg: ml_collections.ConfigDict) -> bool:
    path = stage_dir / "summary.json"
    if not path.is_file():
        return False
    summary = json.loads(path.read_text())
    return int(summary.get("generations", 0)) >= int(cfg.train.num_generations)


def _started(stage_dir: Path) -> bool:
    ckpt = stage_dir / "checkpoints"
    return ckpt.is_dir() and CheckpointManager(ckpt).latest_step() is not None


def _stage_config(stage_dir: Path, built: ml_collections.ConfigDict, sets: list[str]):
    """A started stage continues with its own config.json (the presets may have changed
    since), with the `RESUMABLE_KEYS` of `sets`; another stage uses the `built` config."""
    if not (_started(stage_dir) and (stage_dir / "config.json").is_file()):
        return built
    cfg = load_run_config(stage_dir)
    override(cfg, {k: v for k, v in parse_sets(sets).items() if k in RESUMABLE_KEYS})
    return cfg


def _check_record(run_dir: Path, record: dict) -> None:
    recipe_path = run_dir / RECIPE_FILE
    if recipe_path.is_file():
        stored = json.loads(recipe_path.read_text())
        if stored.get("stages") != record["stages"]:
            raise ValueError(
                f"{run_dir} holds recipe {stored.get('recipe')!r} with stages "
                f"{stored.get('stages')}, not {record['stages']}; choose another --run-dir"
            )
    elif run_dir.is_dir() and any(run_dir.iterdir()):
        raise ValueError(f"{run_dir} is not empty and holds no recipe; choose another --run-dir")


def run_recipe(
    name: str,
    stages: list[tuple[str, ml_collections.ConfigDict]],
    run_dir: Path,
    sets: list[str],
    quiet: bool = False,
) -> dict | None:
    """Trains the stages in order into ``run_dir/<stage name>/``.

    Args:
      name: the recipe's name (written to ``recipe.json``).
      stages: ``(stage name, resolved config)`` in order; the config of every stage after
        the first gets ``train.init_params`` = the previous stage's ``params.npz``. A
        started stage continues with its own config.json instead. A
        ``train.max_wall_time_s`` > 0 is a budget for the whole recipe in this process.
      run_dir: the recipe's run directory.
      sets: the ``--set`` overrides the stages were built with (kept for ``--resume``).

    Returns:
      The last stage's summary (totals over all stages included), or None when the wall
      time budget ran out first (the stage that was running is checkpointed).
    """
    run_dir = Path(run_dir)
    record = {"recipe": name, "stages": [s for s, _ in stages], "sets": list(sets)}
    _check_record(run_dir, record)
    run_dir.mkdir(parents=True, exist_ok=True)
    if not (run_dir / RECIPE_FILE).is_file():
        (run_dir / RECIPE_FILE).write_text(json.dumps(record, indent=2))
    budget = float(stages[0][1].train.max_wall_time_s)
    t0 = time.perf_counter()
    summary = None
    previous: Path | None = None
    for i, (stage_name, built) in enumerate(stages):
        stage_dir = run_dir / stage_name
        if previous is not None:
            built.train.init_params = str(previous / "params.npz")
        cfg = _stage_config(stage_dir, built, sets)
        if not quiet:
            print(f"== stage {i + 1}/{len(stages)}: {stage_name} -> {stage_dir}", flush=True)
        if _finished(stage_dir, cfg):
            if not quiet:
                print("   finished earlier, kept", flush=True)
            summary = json.loads((stage_dir / "summary.json").read_text())
        else:
            if budget > 0:  # what is left of it; a stage this call trains gets >= 1 generation
                left = budget - (time.perf_counter() - t0)
                if left <= 0:
                    return None
                cfg.train.max_wall_time_s = left
            started = _started(stage_dir)
            if not started and stage_dir.exists():
                shutil.rmtree(stage_dir)  # stopped before its first checkpoint: start again
            summary = run(cfg, stage_dir, resume=started, quiet=quiet)
            if summary["stopped_by"] == "train.max_wall_time_s":
                return None  # checkpointed
        previous = stage_dir
    for fname in FINAL_FILES:
        src = previous / fname
        if src.is_file():
            shutil.copy2(src, run_dir / fname)
    return summary

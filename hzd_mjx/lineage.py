"""What trained a parameter file: the chain of runs behind it, with total time and samples.

A run started with ``train.init_params`` (``--init-params``) fine-tunes another run's
policy, so its own ``train_wall_time_s`` is only the last stage. :func:`params_provenance`
walks back through the runs (``summary.json`` "pretraining" where a run recorded it at
training time, else the run's ``config.json`` ``train.init_params``) and adds up the stages.

A stage is a dict ``{"run_dir", "params", "generation", "train_wall_time_s" (s),
"train_samples" (physics steps), "train_device"}``; a value is None where the files do not
say it. Totals are None when any stage's value is unknown.
"""

from __future__ import annotations

import json
from pathlib import Path

from hzd_mjx.checkpoint import load_params_portable
from hzd_mjx.run_logging import read_metrics

_MAX_STAGES = 32


def _read_json(path: Path) -> dict:
    try:
        return json.loads(path.read_text()) if path.is_file() else {}
    except (OSError, json.JSONDecodeError):
        return {}


def _stage(params_path: Path, meta: dict, summary: dict) -> dict:
    """The run that wrote `params_path` (its `summary.json` read as `summary`), up to the
    generation the file was taken at; all None for an unknown file (empty meta and summary)."""
    run_dir = params_path.parent
    generation = meta.get("generation")
    wall, samples = meta.get("walltime_s"), meta.get("env_steps")
    if wall is None or samples is None:
        if generation is not None and generation == summary.get("generations"):
            wall = summary.get("train_wall_time_s") if wall is None else wall
            samples = summary.get("train_samples") if samples is None else samples
        elif generation is not None and (run_dir / "metrics.jsonl").is_file():
            row = next((m for m in read_metrics(run_dir) if m.get("generation") == generation), {})
            wall = row.get("training/walltime_s") if wall is None else wall
            samples = row.get("training/env_steps") if samples is None else samples
    return {
        "run_dir": str(run_dir),
        "params": str(params_path),
        "generation": generation,
        "train_wall_time_s": wall,
        "train_samples": samples,
        "train_device": summary.get("train_device"),
    }


def _earlier_stages(run_dir: Path, summary: dict, depth: int) -> list[dict]:
    """The stages that trained the starting parameters of the run in `run_dir` (whose
    `summary.json` is `summary`)."""
    if "pretraining" in summary:
        return list(summary["pretraining"].get("stages", []))
    init = _read_json(run_dir / "config.json").get("train", {}).get("init_params", "")
    if not init:
        return []
    return params_provenance(init, _depth=depth + 1)["stages"]


def _total(stages: list[dict], key: str) -> float | None:
    values = [s.get(key) for s in stages]
    return None if any(v is None for v in values) else float(sum(values))


def params_provenance(params_path: str | Path, _depth: int = 0) -> dict:
    """The training behind a parameter file.

    Args:
      params_path: a portable ``.npz`` (a run's ``params.npz``, a snapshot such as
        ``params_first_tracking.npz``, or a shipped experiment's).

    Returns:
      ``{"stages": [stage, ...] oldest first, "train_wall_time_s": total s,
      "train_samples": total physics steps, "train_device": the last stage's}``.

    Raises:
      CheckpointError: the file (or one it was fine-tuned from and that still exists) is
        not a portable parameter file.
    """
    path = Path(params_path)
    if _depth > _MAX_STAGES:
        raise ValueError(f"more than {_MAX_STAGES} fine-tuning stages behind {path} (a cycle?)")
    if not path.is_file():  # moved or deleted since: the stage is unknown
        stages = [_stage(path, meta={}, summary={})]
    else:
        _, meta = load_params_portable(path)
        summary = _read_json(path.parent / "summary.json")
        stages = _earlier_stages(path.parent, summary, _depth) + [_stage(path, meta, summary)]
    return {
        "stages": stages,
        "train_wall_time_s": _total(stages, "train_wall_time_s"),
        "train_samples": _total(stages, "train_samples"),
        "train_device": stages[-1]["train_device"],
    }

"""What trained a parameter file: the chain of runs behind it, with total time and samples.

A run started with ``train.init_params`` (``--init-params``) fine-tunes another run's
policy, so its own ``train_wall_time_s`` is only the last stage. :func:`params_provenance`
walks back through the runs (``summary.json`` "pretraining" where a run recorded it at
training time, else the run's ``config.json`` ``train.init_params``) and adds up the stages.

A stage is a dict ``{"run_dir", "params", "generation", "train_wall_time_s" (s),
"train_samples" (physics steps), "train_device"}``; a value is None where the files do not
say it. Totals are None when any stage's value is unknown. A chain that loops (a run
fine-tuned, through its ancestors, from its own parameters) is an error.
"""

from __future__ import annotations

import json
from pathlib import Path

from hzd_mjx.runs.portable import load_params_portable
from hzd_mjx.runs.records import read_metrics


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


def _earlier_stages(run_dir: Path, summary: dict, seen: tuple[Path, ...]) -> list[dict]:
    """The stages that trained the starting parameters of the run in `run_dir` (whose
    `summary.json` is `summary`)."""
    if "pretraining" in summary:
        return list(summary["pretraining"].get("stages", []))
    init = _read_json(run_dir / "config.json").get("train", {}).get("init_params", "")
    if not init:
        return []
    return _provenance(Path(init), seen)["stages"]


def _total(stages: list[dict], key: str) -> float | None:
    values = [s.get(key) for s in stages]
    return None if any(v is None for v in values) else float(sum(values))


def params_provenance(params_path: str | Path) -> dict:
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
      ValueError: the chain of ``train.init_params`` loops back to a file already in it.
    """
    return _provenance(Path(params_path), ())


def _provenance(path: Path, seen: tuple[Path, ...]) -> dict:
    here = path.resolve()
    if here in seen:
        chain = " <- ".join(str(p) for p in (*seen, here))
        raise ValueError(f"the train.init_params chain behind {seen[0]} loops: {chain}")
    seen = (*seen, here)
    if not path.is_file():  # moved or deleted since: the stage is unknown
        stages = [_stage(path, meta={}, summary={})]
    else:
        _, meta = load_params_portable(path)
        summary = _read_json(path.parent / "summary.json")
        stages = _earlier_stages(path.parent, summary, seen) + [_stage(path, meta, summary)]
    return {
        "stages": stages,
        "train_wall_time_s": _total(stages, "train_wall_time_s"),
        "train_samples": _total(stages, "train_samples"),
        "train_device": stages[-1]["train_device"],
    }


def add_pretraining(summary: dict, pretraining: dict) -> None:
    """Adds to a fine-tuning run's summary what trained its starting policy
    (:func:`params_provenance`) and the totals over all stages: ``total_train_wall_time_s``,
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


def stage_histories(pretraining: dict | None) -> list[tuple[str, list[dict]]]:
    """The metrics of the earlier stages up to the generation each handed on (those whose
    run directory is still readable), as ``(run name, rows)``."""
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

"""The training behind a fine-tuned policy: stages found and added up (files only, no JAX)."""

import json
import shutil

import numpy as np
import pytest

from hzd_mjx.runs.checkpoint import CheckpointError, save_params_portable
from hzd_mjx.runs.lineage import add_pretraining, params_provenance


def _fake_run(run_dir, generation, wall_s, samples, init_params="", device="gpu:X x1"):
    """A run directory as `train.run` leaves it, `generation` generations of 10 s / 100 steps
    each up to the summary's totals."""
    run_dir.mkdir(parents=True)
    (run_dir / "config.json").write_text(json.dumps({"train": {"init_params": init_params}}))
    rows = [
        {"generation": g, "training/walltime_s": wall_s * g / generation,
         "training/env_steps": samples * g / generation}
        for g in range(1, generation + 1)
    ]  # fmt: skip
    (run_dir / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    summary = {"train_wall_time_s": wall_s, "train_samples": samples, "generations": generation}
    (run_dir / "summary.json").write_text(json.dumps({**summary, "train_device": device}))
    save_params_portable(run_dir / "params.npz", np.zeros(3), {"generation": generation})
    return run_dir


def test_stages_add_up_through_snapshots_configs_and_summaries(tmp_path):
    a = _fake_run(tmp_path / "a", 4, 400.0, 4000.0, device="gpu:A x1")
    # A snapshot knows its own time; the fine-tune starts from it.
    snap = a / "params_first_tracking.npz"
    save_params_portable(snap, np.zeros(3), {"generation": 2, "walltime_s": 150.0, "env_steps": 7})
    b = _fake_run(tmp_path / "b", 3, 30.0, 300.0, init_params=str(snap), device="gpu:B x1")

    prov = params_provenance(b / "params.npz")  # found through b's config.json
    assert [s["run_dir"] for s in prov["stages"]] == [str(a), str(b)]
    assert prov["train_wall_time_s"] == 180.0 and prov["train_samples"] == 307.0
    assert prov["train_device"] == "gpu:B x1" and prov["stages"][0]["train_device"] == "gpu:A x1"

    # What train.run records in b's summary is used once the parent has moved away.
    summary = json.loads((b / "summary.json").read_text())
    summary["first_meets_tracking"] = {"walltime_s": 20.0, "env_steps": 200.0}
    add_pretraining(summary, params_provenance(snap))
    assert summary["total_train_wall_time_s"] == 180.0
    assert summary["first_meets_tracking"]["total_walltime_s"] == 170.0
    assert summary["first_meets_tracking"]["total_env_steps"] == 207.0
    (b / "summary.json").write_text(json.dumps(summary))
    shutil.rmtree(a)
    assert params_provenance(b / "params.npz")["train_wall_time_s"] == 180.0

    # Without that record the lost parent makes the totals unknown, not wrong.
    summary.pop("pretraining")
    (b / "summary.json").write_text(json.dumps(summary))
    lost = params_provenance(b / "params.npz")
    assert lost["train_wall_time_s"] is None and lost["stages"][-1]["train_wall_time_s"] == 30.0


def test_params_older_than_the_summary_are_timed_from_metrics(tmp_path):
    """A run resumed after its params.npz was copied: the file's generation, not the
    summary's last one, fixes the time."""
    a = _fake_run(tmp_path / "a", 4, 400.0, 4000.0)
    save_params_portable(a / "gen1.npz", np.zeros(3), {"generation": 1})
    prov = params_provenance(a / "gen1.npz")
    assert prov["train_wall_time_s"] == 100.0 and prov["train_samples"] == 1000.0


def test_bad_parameter_file_is_named(tmp_path):
    bad = tmp_path / "params.npz"
    bad.write_text("not an archive")
    with pytest.raises(CheckpointError, match="params.npz") as err:
        params_provenance(bad)
    assert "not a zip archive" in str(err.value) and "allow_pickle" not in str(err.value)


def test_a_looping_init_params_chain_is_an_error(tmp_path):
    """Two runs fine-tuned from each other's parameters (a copied config.json, say)."""
    a = _fake_run(tmp_path / "a", 2, 20.0, 200.0, init_params=str(tmp_path / "b/params.npz"))
    _fake_run(tmp_path / "b", 2, 20.0, 200.0, init_params=str(a / "params.npz"))
    with pytest.raises(ValueError, match="loops") as err:
        params_provenance(a / "params.npz")
    assert str(tmp_path / "b" / "params.npz") in str(err.value)


def test_tracking_progress_plots_all_stages_and_skips_runs_without_evaluations(tmp_path):
    from hzd_mjx.runs import plots

    def history(errors):
        return [
            {"generation": g + 1, "training/walltime_s": 10.0 * (g + 1),
             "eval/tracking_error_max_mps": e, "eval/commands_within_tolerance": 3}
            for g, e in enumerate(errors)
        ]  # fmt: skip

    stages = [("stage 1", history([float("inf"), 0.3])), ("stage 2", history([0.09]))]
    out = plots.tracking_progress(stages, 0.1, tmp_path / "tp.png")
    assert out == tmp_path / "tp.png" and out.stat().st_size > 10_000
    no_eval = [{"generation": 1, "training/walltime_s": 1.0}]
    assert plots.tracking_progress([("a", no_eval)], 0.1, tmp_path / "none.png") is None
    assert not (tmp_path / "none.png").exists()

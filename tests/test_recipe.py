"""Recipes: stages in order, each from the last one's policy; an interrupted recipe continues."""

import json

import numpy as np
import pytest
from test_train import TINY, shared_trainers  # noqa: F401 (tests/ is on sys.path)

from hzd_mjx import train as cli
from hzd_mjx.runs.checkpoint import load_params_portable
from hzd_mjx.runs.recipe import RECIPE_FILE, run_recipe


@pytest.fixture
def tiny_recipe(monkeypatch):
    """A recipe `tiny` of two tiny stages: 2 generations, then 1."""
    monkeypatch.setitem(cli.PRESETS, "first", {**TINY, "train.num_generations": 2})
    monkeypatch.setitem(cli.PRESETS, "second", {**TINY, "train.num_generations": 1})
    monkeypatch.setitem(cli.RECIPES, "tiny", ("first", "second"))
    return "tiny"


def _generations(run_dir):
    return [
        json.loads(x)["generation"] for x in (run_dir / "metrics.jsonl").read_text().splitlines()
    ]


def test_recipe_chains_stages_and_continues_after_running_out_of_time(
    tiny_recipe, tmp_path, capsys
):
    run = tmp_path / "recipe"
    # A budget used up by the first generation: stage 1 stops checkpointed, stage 2 waits.
    args = ["--preset", tiny_recipe, "--run-dir", str(run), "--quiet"]
    assert cli.main([*args, "--set", "train.max_wall_time_s=0.01"]) == 0
    assert f"continue with --resume {run}" in capsys.readouterr().err
    assert _generations(run / "first") == [1] and not (run / "second").exists()

    assert cli.main(["--resume", str(run), "--set", "train.max_wall_time_s=0", "--quiet"]) == 0
    assert "recipe tiny done" in capsys.readouterr().out
    assert _generations(run / "first") == [1, 2], "stage 1 resumed, not restarted"
    assert _generations(run / "second") == [1]
    second_cfg = json.loads((run / "second" / "config.json").read_text())
    assert second_cfg["train"]["init_params"] == str(run / "first" / "params.npz")
    first = json.loads((run / "first" / "summary.json").read_text())
    summary = json.loads((run / "summary.json").read_text())
    assert summary["total_train_wall_time_s"] == pytest.approx(
        first["train_wall_time_s"] + summary["train_wall_time_s"]
    )
    assert summary["total_train_samples"] == first["train_samples"] + summary["train_samples"]
    top, _ = load_params_portable(run / "params.npz")
    np.testing.assert_array_equal(top, load_params_portable(run / "second" / "params.npz")[0])
    assert json.loads((run / RECIPE_FILE).read_text())["stages"] == ["first", "second"]

    # Finished: running it again trains nothing.
    stages = cli.recipe_stages(tiny_recipe, [])
    again = run_recipe(tiny_recipe, stages, run, sets=[], quiet=True)
    assert again["train_wall_time_s"] == summary["train_wall_time_s"]
    assert _generations(run / "first") == [1, 2] and _generations(run / "second") == [1]
    with pytest.raises(ValueError, match="holds recipe 'tiny'"):
        run_recipe("other", stages[:1], run, sets=[], quiet=True)


def test_cli_recipe_config_and_errors(tmp_path, capsys):
    assert cli.main(["--preset", "paper", "--print-config"]) == 0
    out = capsys.readouterr().out
    configs = json.loads(out[out.index("{") :])
    assert list(configs) == ["paper_stage1", "paper_tracking"]
    assert configs["paper_tracking"]["env"]["reward"]["velocity_sigma_mps"] == 0.12
    assert cli.main(["--preset", "paper", "--init-params", "x.npz", "--print-config"]) == 2
    assert "--init-params is for presets" in capsys.readouterr().err
    run = tmp_path / "r"
    run.mkdir()
    (run / RECIPE_FILE).write_text(json.dumps({"recipe": "paper", "stages": [], "sets": []}))
    assert cli.main(["--resume", str(run), "--set", "train.sigma=0.1", "--print-config"]) == 2
    assert "cannot change ['train.sigma']" in capsys.readouterr().err
    assert cli.main(["--run-dir", str(run), "--print-config"]) == 2
    assert "continue it with --resume" in capsys.readouterr().err


def test_recipe_interrupted_anywhere_continues_to_its_end(
    tiny_recipe, tmp_path, monkeypatch, capsys
):
    """Ctrl-C in stage 1's last generation, then in stage 2's first (before any checkpoint of
    it); the presets change in between, and the started stage keeps its own config.json."""
    from test_run_safety import interrupt_at

    from hzd_mjx.runs.presets import PRESETS

    run = tmp_path / "recipe"
    interrupt_at(monkeypatch, ("first", 2), ("second", 1))
    args = ["--preset", tiny_recipe, "--run-dir", str(run), "--quiet"]
    assert cli.main(args) == 130
    assert f"continue with --resume {run}" in capsys.readouterr().err
    assert _generations(run / "first") == [1] and not (run / "second").exists()
    monkeypatch.setitem(PRESETS, "first", {**PRESETS["first"], "train.sigma": 0.05})
    assert cli.main(["--resume", str(run), "--quiet"]) == 130  # now in stage 2
    assert _generations(run / "first") == [1, 2] and (run / "first" / "summary.json").is_file()
    assert cli.main(["--resume", str(run), "--quiet"]) == 0
    captured = capsys.readouterr()
    assert "recipe tiny done" in captured.out and "stopped by" not in captured.err
    assert _generations(run / "first") == [1, 2] and _generations(run / "second") == [1]
    assert json.loads((run / "first" / "config.json").read_text())["train"]["sigma"] == 0.02

"""What a user reads: a quiet start, a short --help, progress lines in words, close-match
hints for a misspelt key or preset. Nothing here compiles MJX."""

import io
import os
import subprocess
import sys
from pathlib import Path

import pytest

from hzd_mjx import _warp_notice
from hzd_mjx import train as cli
from hzd_mjx.es.pace import Pace, evaluations_left
from hzd_mjx.runs.config import build_config
from hzd_mjx.runs.presets import DESCRIPTIONS, PRESETS, RECIPES
from hzd_mjx.runs.records import format_progress

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.timeout(120)


def test_train_help_starts_quietly_and_lists_presets_by_name():
    """A fresh process (MJX imported for the first time): no notice about the absent Warp
    backend, every preset once with its description, no config dump."""
    env = dict(os.environ, PYTHONPATH=str(ROOT), JAX_PLATFORMS="cpu")
    out = subprocess.run(
        [sys.executable, "-m", "hzd_mjx.train", "--help"],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
        timeout=100,
    )
    assert out.returncode == 0, out.stderr
    text = out.stdout + out.stderr
    assert "Failed to import" not in text and "warp" not in text
    assert len(out.stdout.splitlines()) < 70
    for name in [*PRESETS, *RECIPES]:
        assert f"\n  {name} " in out.stdout
    assert "--show-preset" in out.stdout and "train.eval_commands" not in out.stdout


def test_the_filter_drops_only_the_two_warp_lines():
    target = io.StringIO()
    stream = _warp_notice.LineFilter(target)
    print("Failed to import warp:", "No module named 'warp'", file=stream)
    print("a warning that stays", file=stream)
    print("Failed to import mujoco_warp: No module named 'warp'", file=stream)
    stream.write("Failed to import warpx is not one of them\nlast, unterminated")
    stream.close_line()
    assert target.getvalue() == (
        "a warning that stays\nFailed to import warpx is not one of them\nlast, unterminated"
    )


def test_show_preset_prints_the_values_and_names_a_close_one(capsys):
    assert set(DESCRIPTIONS) == set(PRESETS) | set(RECIPES)
    assert cli.main(["--show-preset", "paper"]) == 0
    out = capsys.readouterr().out
    assert "stage paper_stage1" in out and "stage paper_tracking" in out
    assert "env.reward.velocity_sigma_mps = 0.12" in out
    assert cli.main(["--show-preset", "papr_tracking"]) == 2
    assert "did you mean 'paper_tracking'" in capsys.readouterr().err


def test_a_misspelt_key_gets_a_close_match_not_every_key():
    with pytest.raises(KeyError) as err:
        build_config("small", ["train.populaton_size=8"])
    message = err.value.args[0]
    assert "did you mean 'train.population_size'?" in message
    assert "env.reward" not in message
    with pytest.raises(KeyError, match="under 'env.' there are: action_range, command.*"):
        build_config("small", ["env.nothing_like_it=1"])


def test_progress_line_writes_falls_in_words_and_rounds():
    row = {
        "es/fitness_mean": 59.740447998046875,
        "es/fitness_max": 64.8,
        "training/fall_rate": 0.0625,
        "training/sps": 9876.5,
        "training/eta_s": 75.0,
        "eval/episode_reward": 59.740447998046875,
        "eval/velocity_error_mps": 0.49,
        "eval/tracking_error_max_mps": float("inf"),
        "eval/falls": 1.0,
        "eval/commands_within_tolerance": 3.0,
        "eval/meets_tracking": 0.0,
    }
    line = format_progress(10, 10, row, eval_episodes=21)
    assert "1 of 21 evaluation episodes fell, 3 of 21 within tolerance" in line
    assert "inf" not in line and "59.740" not in line and "eval return 59.7" in line
    assert "ETA 0:01:15" in line
    del row["training/eta_s"]
    assert "ETA after the next generation" in format_progress(1, 10, row)


def test_eta_leaves_out_the_compiling_first_generation_and_evaluation():
    pace = Pace()
    pace.add(60.0)  # generation 1: compiles
    assert pace.eta_s(9) is None
    pace.add(2.0, evaluation_s=50.0)  # the first evaluation compiles too
    pace.add(4.0)
    assert pace.eta_s(7, 2) == pytest.approx(7 * 3.0)
    pace.add(3.0, evaluation_s=5.0)
    assert pace.eta_s(6, 2) == pytest.approx(6 * 3.0 + 2 * 5.0)
    assert pace.eta_s(0) == 0.0
    cfg = build_config("small", []).train  # 10 generations, evaluated every 5
    assert evaluations_left(cfg, 3, 10) == 2 and evaluations_left(cfg, 5, 10) == 1


def test_ppo_progress_line_uses_the_same_words():
    from hzd_mjx.ppo.recorder import _progress_line

    row = {
        "eval/episode_reward": 12.345,
        "eval/tracking_error_max_mps": float("inf"),
        "eval/falls": 2.0,
        "eval/commands_within_tolerance": 4.0,
        "training/control_steps": 2e6,
        "training/sps": 123456.0,
        "training/walltime_s": 99.0,
    }
    line = _progress_line(3, 10, 21, row)
    assert "2 of 21 evaluation episodes fell, 4 of 21 within tolerance" in line
    assert "inf" not in line and "eval return 12.3 |" in line

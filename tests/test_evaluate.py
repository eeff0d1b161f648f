"""The evaluation pipeline on a tiny protocol (nominal gait): files, keys, sane values."""

import json
from pathlib import Path

import numpy as np
import pytest
from figures import assert_axes_contain_data, kept_figures

from hzd_mjx import evaluate as ev
from hzd_mjx import evaluation

TINY = evaluation.Protocol(
    tracking_seconds=0.8,  # the schedule's length too: one compiled MJX episode shape for both
    steady_state_from_s=0.4,
    tracking_vx=(0.0,),
    tracking_vy=(0.0,),
    schedule=((0.0, 0.0), (0.2, 0.0)),
    schedule_segment_s=0.4,
    limit_cycle_vx=0.0,
    push_walk_vx=0.0,
    push_start_s=0.2,
    push_duration_s=0.3,
    push_episode_s=0.8,
    push_magnitudes_N=(0, 400),
    response_vx=0.0,
)


@pytest.mark.parametrize("engine", ["mujoco_full", "mjx"])
def test_evaluate_engine_on_nominal_gait(tmp_path, engine, monkeypatch):
    policy = evaluation.load_inputs(None).policy
    with kept_figures(monkeypatch) as figs:
        res = evaluation.evaluate_engine(engine, policy, TINY, tmp_path, print)
    assert len(figs) == 3
    for fig in figs:  # a tiny run's figures show all of their data
        assert_axes_contain_data(fig)
    # Stepping in place at zero command for 1 s: no fall; the step averages of the first
    # second still hold the start-up sway (about 0.45 m/s in the full model), so the bound
    # here only catches a broken pipeline (an unmeasured error is inf).
    assert res["falls"] == 0
    assert res["tracking_abs_error_max_mps"] < 0.8
    # |mean - command| <= mean |. - command| (triangle inequality), per command and overall.
    assert res["tracking_mean_velocity_error_max_mps"] <= res["tracking_abs_error_max_mps"]
    # 0 N is survived; 400 N for 0.3 s topples it in every direction.
    for name in ("forward", "backward", "lateral"):
        assert res[f"push_{name}_max_N"] == 0.0
    for name in ("tracking", "limit_cycle", "push_response"):
        assert (tmp_path / f"{name}_{engine}.png").stat().st_size > 1000


class _SteppingEngine:
    """Steps of 10 ticks whose averages miss the command by 0.03 m/s, 0.15 m/s at
    vx = 1.0; a fall halfway at vx = -0.5 (the real MJX engine runs in the tests above)."""

    def __init__(self, policy):
        self.policy = policy

    def batch(self, commands, forces):
        b, n = commands.shape[:2]
        miss = np.where(commands[..., :1] == 1.0, 0.15, 0.03)
        fallen = (commands[:, :, 0] == -0.5) & (np.arange(n) >= n // 2)
        return {
            "num_steps": np.tile(np.arange(n) // 10, (b, 1)),
            "step_velocity": commands + miss,
            "velocity_filtered": commands + miss,
            "fallen": fallen,
        }


def test_walk_check_reports_each_command_and_draws_the_schedule(tmp_path, monkeypatch):
    """The first command's check: one batch, a row per command (within, over, fell), its
    file, and a figure that shows its data."""
    from types import SimpleNamespace

    from hzd_mjx.evaluation import walk_check

    monkeypatch.setattr(walk_check, "MJXEngine", _SteppingEngine)
    check = walk_check.WalkCheck(seconds=4.0, steady_state_from_s=2.0)
    policy = SimpleNamespace(env=SimpleNamespace(dt=0.02))
    with kept_figures(monkeypatch) as figs:
        result = walk_check.run_walk_check(policy, tmp_path, check)
    assert_axes_contain_data(figs[0])
    rows = {tuple(r["command_mps"]): r for r in result["tracking"]}
    assert rows[(0.5, 0.0)]["abs_error_mps"] == pytest.approx([0.03, 0.03], abs=1e-6)
    assert rows[(-0.5, 0.0)]["fell"] and result["falls"] == 1
    assert result["commands_within_tolerance"] == 5 and not result["schedule_fell"]
    assert json.loads((tmp_path / walk_check.RESULT_FILE).read_text())["falls"] == 1
    text = walk_check.format_walk_check(result)
    assert "(+1.00, +0.00) m/s   0.15, 0.15 m/s  over" in text
    assert "(-0.50, +0.00) m/s   fell" in text
    assert "5 of 7 commands within 0.1 m/s, 1 of 7 fell" in text


def test_cli_errors_and_summary(tmp_path, capsys):
    assert ev.main([str(tmp_path / "missing")]) == 2
    assert "does not exist" in capsys.readouterr().err
    (tmp_path / "run").mkdir()
    np.savez(tmp_path / "run" / "params.npz", params=np.zeros(7))
    assert ev.main([str(tmp_path / "run")]) == 2
    assert "params.npz" in capsys.readouterr().err
    assert ev.main([str(tmp_path / "run"), "--params", str(tmp_path / "none.npz")]) == 2
    assert "no parameter file" in capsys.readouterr().err
    assert ev.main([str(tmp_path / "run"), "--generation", "5"]) == 2
    assert "no checkpoint found" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        ev.main([str(tmp_path / "run"), "--generation", "5", "--params", "x.npz"])
    assert "cannot be combined" in capsys.readouterr().err
    assert evaluation.largest_survived([0, 10, 20, 30], [False, False, True, False]) == 10.0
    acc = evaluation.acceptance(
        {
            "falls": 0,
            "tracking_abs_error_max_mps": 0.05,
            "push_forward_max_N": 40,
            "push_backward_max_N": 40,
        }
    )
    assert acc == {
        "no_falls": True,
        "tracking_error_le_0p1_mps": True,
        "push_forward_ge_40N": True,
        "push_backward_ge_45N": False,
    }
    json.dumps(acc)


def test_limit_cycle_metrics_on_a_synthetic_symmetric_gait():
    """A gait whose right-stance steps are the mirror of its left-stance steps scores 0."""
    from hzd_mjx.cassie import constants as c

    n_steps, per = 12, 10
    t = np.arange(n_steps * per)
    phase = (t % per) / per
    stance = (t // per) % 2
    leg_a = np.stack([0.1 * np.sin(np.pi * phase + k) for k in range(5)], axis=1)
    leg_b = np.stack([0.1 * np.cos(np.pi * phase + k) for k in range(5)], axis=1)
    left = np.where(stance[:, None] == 0, leg_a, leg_b)
    right = np.where(stance[:, None] == 0, leg_b, leg_a) * c.MIRROR_SIGN
    rec = {
        "num_steps": t // per,
        "stance": stance,
        "joint_pos": np.concatenate([left, right], axis=1),
        "joint_vel": np.zeros((len(t), 10)),
        "fallen": np.zeros(len(t), bool),
    }
    m = evaluation.limit_cycle_metrics(rec, dt=0.02, t_from=0.0)
    assert m["limit_cycle_symmetry_error"] < 1e-6
    assert m["limit_cycle_spread_rad"] < 1e-6
    rec["joint_pos"][:, 5:] += 0.05 * (stance[:, None] == 1)  # break the symmetry
    m = evaluation.limit_cycle_metrics(rec, dt=0.02, t_from=0.0)
    assert m["limit_cycle_symmetry_error"] > 0.01


# ------------------------------------------------- inputs checked before anything is written
NUM_PARAMS = 5069


def _run(path, params=None, meta=None, config=None):
    """A fabricated run directory: config.json (`config`, default {}) and params.npz."""
    from hzd_mjx.runs.checkpoint import save_params_portable

    path.mkdir(parents=True, exist_ok=True)
    (path / "config.json").write_text(json.dumps(config or {}))
    params = np.zeros(NUM_PARAMS, np.float32) if params is None else params
    save_params_portable(path / "params.npz", params, meta or {})
    return path


def _refused(capsys, argv, *needles):
    """main(argv) exits 2 before writing anything; stderr names every needle."""
    run = argv[0]
    before = sorted(p.name for p in Path(run).iterdir()) if Path(run).is_dir() else None
    assert ev.main(argv) == 2
    err = capsys.readouterr().err
    for needle in needles:
        assert needle in err, (needle, err)
    assert "Traceback" not in err
    if before is not None:
        assert sorted(p.name for p in Path(run).iterdir()) == before
    return err


def test_cli_refuses_a_config_key_from_another_version(tmp_path, capsys):
    run = _run(tmp_path / "run", config={"env": {"bogus_key": 1}})
    _refused(capsys, [str(run)], "config.json", "bogus_key", "another version")


def test_cli_refuses_non_finite_parameters(tmp_path, capsys):
    params = np.zeros(NUM_PARAMS, np.float32)
    params[[3, 70]] = [np.nan, np.inf]
    run = _run(tmp_path / "run", params)
    _refused(capsys, [str(run)], "params.npz", "2 of 5069", "not finite")


def test_cli_names_a_bad_params_path_or_shape(tmp_path, capsys):
    run = _run(tmp_path / "run")
    short = _run(tmp_path / "short", np.zeros(7, np.float32))
    _refused(capsys, [str(run), "--params", str(short / "params.npz")], "short", "(7,)", "5069")
    text = tmp_path / "params.txt"
    text.write_text("0.0 1.0\n")
    err = _refused(capsys, [str(run), "--params", str(text)], "params.txt")
    assert "allow_pickle" not in err  # numpy's advice to load untrusted files unsafely


def test_cli_refuses_corrupt_metrics_behind_the_params(tmp_path, capsys):
    # A snapshot without its own time: lineage reads metrics.jsonl at its generation.
    run = _run(tmp_path / "run", meta={"generation": 2})
    (run / "metrics.jsonl").write_text('{"generation": 1}\n{"generation": 2, "train\n')
    _refused(capsys, [str(run)], "metrics.jsonl", "line 2")


def test_cli_refuses_a_looping_init_params_chain(tmp_path, capsys):
    a, b = tmp_path / "a", tmp_path / "b"
    _run(a, config={"train": {"init_params": str(b / "params.npz")}})
    _run(b, config={"train": {"init_params": str(a / "params.npz")}})
    _refused(capsys, [str(a)], "loops")


def test_shipped_experiment_inputs_load(tmp_path):
    """An experiment's config.json from before the redesign (`train.domain_randomization`)
    and its params load with today's code (the full evaluation is on GPU, not here)."""
    import shutil

    src = Path(__file__).resolve().parents[1] / "experiments" / "paper_h200_tracking_23min"
    for name in ("config.json", "params.npz", "summary.json"):
        shutil.copy(src / name, tmp_path / name)
    assert "domain_randomization" in json.loads((tmp_path / "config.json").read_text())["train"]
    inputs = evaluation.load_inputs(tmp_path)
    assert inputs.policy.params.shape == (NUM_PARAMS,)
    assert bool(np.all(np.isfinite(np.asarray(inputs.policy.params))))
    assert inputs.policy.env.config.policy.mirror_observation
    assert inputs.provenance["stages"][-1]["params"] == str(tmp_path / "params.npz")


def test_cli_writes_the_keys_of_a_shipped_evaluation(tmp_path, monkeypatch):
    """evaluation.json holds the keys of a shipped one (a tiny protocol for --quick, the
    full model only), the protocol it ran and no training time for a fabricated run."""
    from hzd_mjx.evaluation import protocol

    monkeypatch.setattr(protocol, "QUICK", TINY)
    run = _run(tmp_path / "run")
    assert ev.main([str(run), "--engines", "mujoco_full", "--quick"]) == 0
    got = json.loads((run / "evaluation.json").read_text())
    src = Path(__file__).resolve().parents[1] / "experiments" / "paper_h200_tracking_23min"
    shipped = json.loads((src / "evaluation.json").read_text())
    assert list(got["mujoco_full"]) == list(shipped["mujoco_full"])
    assert list(got["mujoco_full"]["acceptance"]) == list(shipped["mujoco_full"]["acceptance"])
    assert set(got) == set(shipped) - {"mjx", "video"}
    assert got["protocol"]["tracking_seconds"] == TINY.tracking_seconds
    assert got["train_wall_time_s"] is None and len(got["train_stages"]) == 1
    assert (run / "tracking_mujoco_full.png").is_file()


def test_the_tracking_part_of_the_acceptance_keeps_the_key_order():
    """acceptance() is tracking_acceptance() plus the pushes, its keys in the order every
    shipped evaluation.json has; tracking_acceptance() needs no push keys."""
    from hzd_mjx.evaluation.metrics import acceptance, tracking_acceptance

    tracked = {
        "falls": 0,
        "tracking_abs_error_max_mps": 0.12,
        "tracking_yaw_rate_error_max_radps": 0.01,
    }
    assert tracking_acceptance(tracked) == {
        "no_falls": True,
        "tracking_error_le_0p1_mps": False,
        "yaw_rate_error_le_0p05_radps": True,
    }
    full = acceptance({**tracked, "push_forward_max_N": 40.0, "push_backward_max_N": 40.0})
    assert list(full) == [
        "no_falls",
        "tracking_error_le_0p1_mps",
        "push_forward_ge_40N",
        "push_backward_ge_45N",
        "yaw_rate_error_le_0p05_radps",
    ]
    assert [full["push_forward_ge_40N"], full["push_backward_ge_45N"]] == [True, False]


def test_fail_fast_stops_at_the_first_engine_whose_tracking_fails(tmp_path, monkeypatch):
    """With --fail-fast a tracking test that misses the acceptance ends the evaluation:
    no schedule, limit cycle or pushes for that engine, no engine after it."""
    from hzd_mjx.evaluation import protocol

    monkeypatch.setattr(protocol, "QUICK", TINY)
    # the nominal gait on the tiny protocol: judged against a bar it cannot meet
    monkeypatch.setattr(
        protocol,
        "tracking_acceptance",
        lambda r: {"no_falls": True, "tracking_error_le_0p1_mps": False},
    )
    run = _run(tmp_path / "run")
    argv = [str(run), "--engines", "mujoco_full", "mjx", "--quick", "--fail-fast"]
    assert ev.main(argv) == 0
    got = json.loads((run / "evaluation.json").read_text())
    assert "mjx" not in got and got["stopped"].startswith("mujoco_full: ")
    full = got["mujoco_full"]
    assert "stopped" in full and "push_forward_max_N" not in full and "schedule_fell" not in full
    assert full["acceptance"]["no_falls"] == (full["falls"] == 0)
    assert sorted(p.name for p in run.glob("*.png")) == []  # no plot of what did not run

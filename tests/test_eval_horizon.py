"""benchmarks.eval_horizon: the run's in-training evaluation at several episode lengths.

The MJX rollout itself is covered by the training tests; here the evaluation function is
replaced by a fake that records what it was built with, so these tests compile nothing."""

import json

import jax
import numpy as np
import pytest

from benchmarks import common
from benchmarks import eval_horizon as eh

NUM_PARAMS = 5069


def _run(path, config=None, meta=None):
    from hzd_mjx.runs.checkpoint import save_params_portable

    path.mkdir(parents=True, exist_ok=True)
    (path / "config.json").write_text(json.dumps(config or {"train": {"seed": 3}}))
    save_params_portable(path / "params.npz", np.zeros(NUM_PARAMS, np.float32), meta or {})
    return path


@pytest.fixture
def fake_eval(monkeypatch):
    """make_tracking_eval_fn replaced: the worst error grows with the episode length."""
    built = []

    def make(env, spec, cfg):
        ticks = int(cfg.eval_episode_length_ticks)
        built.append((ticks, cfg))

        def evaluate(params, key):  # jitted by the benchmark: the key comes out by callback
            jax.debug.callback(lambda k: built.append(("key", np.asarray(k))), key)
            worst = 0.05 + ticks / 10000.0
            return {
                **{k: 0.0 for k in eh.KEYS},
                "eval/tracking_error_max_mps": worst,
                "eval/tracking_error_max_vy_mps": worst,
                "eval/commands_within_tolerance": 21.0 if worst <= 0.1 else 18.0,
                "eval/meets_tracking": float(worst <= 0.1),
            }

        return evaluate

    monkeypatch.setattr(eh.tracking, "make_tracking_eval_fn", make)
    return built


@pytest.mark.timeout(120)
def test_each_length_is_the_runs_own_evaluation_at_that_length(tmp_path, fake_eval, capsys):
    run = _run(tmp_path / "run")
    assert eh.main([str(run), "--ticks", "400", "1000"]) == 0
    out = capsys.readouterr().out
    assert "400 ticks (8 s): worst 0.090" in out and "1000 ticks (20 s): worst 0.150" in out
    (t1, cfg1), k1, (t2, cfg2), k2 = fake_eval
    assert (t1, t2) == (400, 1000)
    assert cfg1 is not cfg2  # each length on a copy of the run's train config
    # a file that names no generation: the run's k_eval, split(PRNGKey(train.seed), 3)[2]
    want = np.asarray(jax.random.split(jax.random.PRNGKey(3), 3)[2])
    np.testing.assert_array_equal(k1[1], want)
    np.testing.assert_array_equal(k2[1], want)
    assert "acceptance" not in out  # no evaluation.json beside params.npz


@pytest.mark.timeout(120)
def test_write_keeps_rows_and_the_acceptance_beside_them(tmp_path, fake_eval, monkeypatch):
    monkeypatch.setattr(common, "RESULTS_DIR", tmp_path / "results")
    monkeypatch.setattr(common, "RESULTS_MD", tmp_path / "RESULTS.md")
    run = _run(tmp_path / "run", meta={"generation": 51})
    (run / "gen51").mkdir()
    (run / "gen51" / "evaluation.json").write_text(
        json.dumps({"mjx": {eh.ACCEPTANCE_KEY: 0.126}, "mujoco_full": {eh.ACCEPTANCE_KEY: 0.131}})
    )
    (run / "params.npz").rename(run / "params_gen51.npz")
    argv = [str(run), "--params", str(run / "params_gen51.npz"), "--ticks", "500", "--write"]
    assert eh.main(argv) == 0
    # the key training evaluated generation 51 with: fold_in(split(PRNGKey(3), 3)[2], 51)
    want = jax.random.fold_in(jax.random.split(jax.random.PRNGKey(3), 3)[2], 51)
    np.testing.assert_array_equal(fake_eval[1][1], np.asarray(want))
    (path,) = (tmp_path / "results").glob("eval_horizon-*.json")
    data = json.loads(path.read_text())
    (row,) = data["rows"]
    assert row["ticks"] == 500 and row["seconds"] == pytest.approx(10.0)
    assert row["meets_tracking"] is True and row["tracking_error_max_mps"] == pytest.approx(0.1)
    assert data["acceptance_tracking_error_max_mps"] == {"mjx": 0.126, "mujoco_full": 0.131}
    line = (tmp_path / "RESULTS.md").read_text()
    assert "0.100 m/s at 500 ticks" in line and "acceptance mjx 0.126, mujoco_full 0.131" in line


def test_the_acceptance_is_read_only_for_the_same_policy(tmp_path):
    (tmp_path / "evaluation.json").write_text(json.dumps({"mjx": {eh.ACCEPTANCE_KEY: 0.09}}))
    assert eh.acceptance_errors(tmp_path / "params.npz") == {"mjx": 0.09}
    # a candidate's own evaluation, never the run's final one
    assert eh.acceptance_errors(tmp_path / "params_gen7.npz") == {}
    (tmp_path / "gen7").mkdir()
    (tmp_path / "gen7" / "evaluation.json").write_text(json.dumps({"mjx": {"falls": 0}}))
    assert eh.acceptance_errors(tmp_path / "params_gen7.npz") == {}


@pytest.mark.timeout(60)
def test_bad_input_is_named(tmp_path, capsys, fake_eval):
    with pytest.raises(SystemExit):
        eh.main([str(tmp_path), "--ticks", "1"])
    assert "--ticks must be at least 2" in capsys.readouterr().err
    assert eh.main([str(tmp_path / "nowhere")]) == 2
    assert "nowhere does not exist" in capsys.readouterr().err
    assert eh.main([str(tmp_path)]) == 2
    assert "no config.json" in capsys.readouterr().err
    run = _run(tmp_path / "run", config={"train": {"populaton_size": 8}})
    assert eh.main([str(run)]) == 2
    err = capsys.readouterr().err
    assert "populaton_size" in err and "Traceback" not in err
    assert fake_eval == []  # nothing was evaluated

"""The ES trainer on the tiny Cassie config: updates, exact resume, CLI errors."""

import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hzd_mjx import policy as pol
from hzd_mjx import train as cli
from hzd_mjx.cassie import randomize, tracking
from hzd_mjx.cassie.env import CassieWalk
from hzd_mjx.es import generation as es_generation
from hzd_mjx.es import rollout as es_rollout
from hzd_mjx.es import train as es_train
from hzd_mjx.runs import fingerprint, runner
from hzd_mjx.runs.checkpoint import CheckpointError, load_params_portable
from hzd_mjx.runs.config import build_config, load_run_config, override
from hzd_mjx.runs.overrides import flatten
from hzd_mjx.runs.records import format_progress

EVAL_FN = tracking.make_tracking_eval_fn
TINY = {
    "train.population_size": 4,
    "train.episode_length_ticks": 5,
    "train.eval_every": 2,
    # 1.2 s: walking steps end in the last 0.6 s, so the tracking check measures something;
    # every tiny run of every file shares this one compiled evaluation.
    "train.eval_episode_length_ticks": 60,
    "train.eval_commands": ((0.0, 0.0), (0.5, 0.0)),
    "train.checkpoint_every": 1,
    "env.command.resample_times_s": (),
}


#: `train` keys only the host loop reads (`init_params`: the start of the state, an input of
#: the compiled generation), and those only the evaluation reads.
_HOST_KEYS = (
    "num_generations",
    "max_wall_time_s",
    "checkpoint_every",
    "keep_checkpoints",
    "init_params",
)
_EVAL_KEYS = ("eval_every", "eval_episode_length_ticks", "eval_commands", "tracking_tolerance_mps")


@pytest.fixture(scope="module", autouse=True)
def shared_trainers():
    """Trainers of one env and train config share their compiled generation (and, where the
    evaluation settings match too, their compiled evaluation): a new trainer traces and
    compiles MJX again, seconds to minutes on CPU. Its own `init` (seed, init_params) stays.
    Module scope: the patch must not outlive this file (other files train envs of their own,
    without a ``config``, in whatever order a parallel run gives them)."""
    real, cache = es_train.make_trainer, {}

    def make_trainer(env, train_cfg, **kwargs):
        trainer = real(env, train_cfg, **kwargs)  # builds jit wrappers; compiles nothing yet
        if not hasattr(env, "config"):  # a toy env: compiles in about a second
            return trainer
        train = {k: v for k, v in train_cfg.to_dict().items() if k not in _HOST_KEYS}
        fns = sorted((k, v is None) for k, v in kwargs.items() if k != "init_params")
        gen_key = json.dumps(
            [env.config.to_dict(), {k: train[k] for k in train if k not in _EVAL_KEYS}, fns],
            default=str,
        )
        # The strategy changes the generation only: trainers that differ in it share the
        # compiled evaluation.
        shared = {k: v for k, v in train.items() if k != "strategy"}
        eval_key = json.dumps([env.config.to_dict(), shared, fns], default=str)
        generation = cache.setdefault(gen_key, trainer.generation)
        evaluate = cache.setdefault(eval_key, trainer.evaluate)
        return trainer._replace(generation=generation, evaluate=evaluate)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(es_train, "make_trainer", make_trainer)
        yield


def _tiny_config(num_generations, **extra):
    cfg = build_config("small", [])
    override(cfg, {**TINY, "train.num_generations": num_generations, **extra})
    return cfg


@pytest.fixture(scope="module")
def straight(tmp_path_factory):
    """A 4-generation tiny run, uninterrupted: the reference of the resume tests."""
    run_dir = tmp_path_factory.mktemp("straight") / "run"
    summary = runner.run(_tiny_config(4), run_dir, quiet=True)
    return run_dir, summary


def test_two_generations_change_params_and_stay_finite():
    cfg = _tiny_config(2)
    env = CassieWalk(cfg.env)  # the runs' env: their compiled generation is reused
    spec, theta0 = pol.make_policy_spec(env, jax.random.PRNGKey(int(cfg.train.seed)))
    make_policy, params, history = es_train.train(
        env, cfg.train, randomization_fn=None, make_eval_fn=EVAL_FN
    )
    assert params.shape == (5069,) == theta0.shape
    assert not np.allclose(np.asarray(params), np.asarray(theta0))
    assert len(history) == 2
    for h in history:
        assert np.isfinite(h["es/fitness_mean"]) and h["es/num_nonfinite"] == 0
    assert "eval/episode_reward" in history[-1]
    action = make_policy(params)(jnp.zeros(12))
    assert action.shape == (45,) and np.all((np.asarray(action) >= 0) & (np.asarray(action) <= 1))


@pytest.mark.timeout(900)
def test_compile_ahead_times_the_first_generation_of_each_process(tmp_path):
    """The tracing and XLA seconds land in the row of the generation that compiled: the
    first one of the run and the first one after a resume, no other."""
    from hzd_mjx.runs.records import read_metrics

    ahead = {"train.compile_ahead": True}
    runner.run(_tiny_config(2, **ahead), tmp_path / "run", quiet=True)
    cfg = load_run_config(tmp_path / "run")
    override(cfg, {"train.num_generations": 3})
    runner.run(cfg, tmp_path / "run", resume=True, quiet=True)
    rows = read_metrics(tmp_path / "run")
    timed = [r["generation"] for r in rows if "timing/compile_s" in r]
    assert [r["generation"] for r in rows] == [1, 2, 3] and timed == [1, 3]
    assert all(r["timing/lower_s"] > 0.0 and r["timing/compile_s"] > 0.0 for r in rows[::2])


def test_resume_two_plus_two_equals_four(tmp_path, straight):
    straight_dir, summary = straight
    straight = np.load(straight_dir / "params.npz")["params"]
    assert summary["generations"] == 4

    cfg2 = _tiny_config(2)
    runner.run(cfg2, tmp_path / "split", quiet=True)
    assert (
        cli.main(
            ["--resume", str(tmp_path / "split"), "--set", "train.num_generations=4", "--quiet"]
        )
        == 0
    )
    resumed = np.load(tmp_path / "split" / "params.npz")["params"]
    np.testing.assert_array_equal(straight, resumed)
    lines = (tmp_path / "split" / "metrics.jsonl").read_text().splitlines()
    assert [json.loads(x)["generation"] for x in lines] == [1, 2, 3, 4]
    walltimes = [json.loads(x)["training/walltime_s"] for x in lines]
    assert walltimes == sorted(walltimes), "wall time must carry over the resume"
    for name in ("config.json", "training_curve.png", "summary.json", "tensorboard"):
        assert (tmp_path / "split" / name).exists(), name

    # Any kept generation exports as a portable file with its own time and samples.
    last = runner.export_generation_params(straight_dir, 4)
    np.testing.assert_array_equal(load_params_portable(last)[0], straight)
    third, meta = load_params_portable(runner.export_generation_params(straight_dir, 3))
    assert not np.array_equal(third, straight)
    row = json.loads((straight_dir / "metrics.jsonl").read_text().splitlines()[2])
    assert meta["generation"] == 3
    assert meta["walltime_s"] == row["training/walltime_s"] > 0
    assert meta["env_steps"] == row["training/env_steps"] > 0
    with pytest.raises(CheckpointError, match=r"available: \[2, 3, 4\]"):
        runner.export_generation_params(straight_dir, 1)


@pytest.mark.timeout(600)
def test_a_decaying_step_size_resumes_where_it_stopped(tmp_path, straight):
    """The decay's update count is in the checkpointed optimizer state: 2 + 2 generations
    give the 4 of one process, and they differ from the constant step's."""
    decay = {
        "train.learning_rate_final": 0.002,
        "train.learning_rate_decay_from": 1,
        "train.learning_rate_decay_generations": 2,
    }
    whole = runner.run(_tiny_config(4, **decay), tmp_path / "whole", quiet=True)
    assert whole["generations"] == 4
    runner.run(_tiny_config(2, **decay), tmp_path / "split", quiet=True)
    argv = ["--resume", str(tmp_path / "split"), "--set", "train.num_generations=4", "--quiet"]
    assert cli.main(argv) == 0
    whole_params = np.load(tmp_path / "whole" / "params.npz")["params"]
    split_params = np.load(tmp_path / "split" / "params.npz")["params"]
    np.testing.assert_array_equal(whole_params, split_params)
    constant = np.load(straight[0] / "params.npz")["params"]
    assert not np.array_equal(whole_params, constant)


def test_cli_rejects_a_bad_step_size_decay(capsys):
    bad = [
        ("train.learning_rate_final=-0.001", "learning_rate_final"),
        ("train.learning_rate_final=0.5", "learning_rate_final"),
        ("train.learning_rate_decay_generations=0", "learning_rate_decay_generations"),
    ]
    for kv, name in bad:
        argv = ["--set", "train.learning_rate_final=0.001", "--set", kv, "--print-config"]
        assert cli.main(argv) == 2, kv
        assert name in capsys.readouterr().err, kv
    argv = ["--set", "train.learning_rate_final=0.001", "--set", "train.strategy=snes"]
    assert cli.main([*argv, "--print-config"]) == 2
    assert "open_es" in capsys.readouterr().err


def test_run_figures_fit_the_tiny_run(straight, tmp_path, monkeypatch):
    """The training curve and the tracking progress of a 4-generation run show all of
    their data, generations and counts on integer ticks."""
    from figures import assert_axes_contain_data, assert_integer_ticks, kept_figures

    from hzd_mjx.runs import plots
    from hzd_mjx.runs.records import read_metrics

    history = read_metrics(straight[0])
    with kept_figures(monkeypatch) as figs:
        plots.training_curve(history, tmp_path / "curve.png")
        plots.tracking_progress([("run", history)], 0.1, tmp_path / "progress.png")
    curve, progress = figs
    for fig in figs:
        assert_axes_contain_data(fig)
    assert_integer_ticks(curve.axes[0].xaxis)
    assert_integer_ticks(progress.axes[1].yaxis)


def test_default_command_fine_tunes_the_shipped_policy_and_checks_it(tmp_path, monkeypatch, capsys):
    """A bare ``python -m hzd_mjx.train`` runs the demo preset: the shipped policy on the task
    that trained it, then the walking check (faked here: it is tested in test_evaluate),
    then what was written and what to run next. Its episodes are cut to TINY's so the
    compiled generation of the runs above is reused."""
    from hzd_mjx.runs import presets

    shipped = Path(__file__).resolve().parents[1] / "experiments/paper_h200_tracking_23min"
    assert cli.main(["--print-config"]) == 0
    out = capsys.readouterr().out
    demo = json.loads(out[out.index("{") :])
    assert Path(demo["train"]["init_params"]) == presets.SHIPPED_POLICY == shipped / "params.npz"
    assert demo["env"] == json.loads(json.dumps(load_run_config(shipped).env.to_dict()))

    checked = []
    monkeypatch.setattr(cli, "walk_check", checked.append)
    tiny = {**TINY, "train.num_generations": 2, "env.randomize.enabled": False}
    tiny |= {"env.reward.velocity_sigma_mps": 0.25, "train.episode_keys": "generation"}
    tiny |= {"train.learning_rate": 0.01}
    sets = [x for k, v in tiny.items() if k != "train.eval_every" for x in ("--set", f"{k}={v}")]
    assert cli.main(["--run-dir", str(tmp_path / "demo"), "--quiet", *sets]) == 0
    assert checked == [tmp_path / "demo"]
    out = capsys.readouterr().out
    assert "this run (demo)" in out and "the walking is the shipped policy's" in out
    assert "params.npz" in out and f"python -m hzd_mjx.evaluate {tmp_path / 'demo'}" in out
    summary = json.loads((tmp_path / "demo" / "summary.json").read_text())
    assert summary["pretraining"]["stages"][-1]["run_dir"].endswith("paper_h200_tracking_23min")
    assert cli.main(["--preset", "small", "--print-config"]) == 0  # the smoke test stays


def test_resume_rejects_other_config_and_missing_checkpoint(tmp_path, straight, capsys):
    import shutil

    shutil.copytree(straight[0], tmp_path / "run")
    stored = json.loads((tmp_path / "run" / "config.json").read_text())
    stored["train"]["sigma"] = 0.5
    (tmp_path / "run" / "config.json").write_text(json.dumps(stored))
    with pytest.raises(CheckpointError, match="sigma"):
        runner.run(load_run_config(tmp_path / "run"), tmp_path / "run", resume=True, quiet=True)
    assert cli.main(["--resume", str(tmp_path / "nothing")]) == 2
    assert "not found" in capsys.readouterr().err


def test_cli_rejects_unknown_keys_and_bad_values(capsys):
    assert cli.main(["--set", "train.populaton_size=8"]) == 2
    err = capsys.readouterr().err
    assert "unknown config key 'train.populaton_size'; did you mean 'train.population_size'" in err
    assert cli.main(["--set", "train.population_size=7", "--print-config"]) == 2
    assert "even" in capsys.readouterr().err
    assert cli.main(["--preset", "nope"]) == 2
    assert "unknown preset" in capsys.readouterr().err
    assert cli.main(["--set", "env.command.vx_range_mps=(1.0, -1.0)", "--print-config"]) == 2
    assert "vx_range_mps" in capsys.readouterr().err
    assert cli.main(["--set", "noequals"]) == 2
    assert cli.main(["--preset", "paper_tracking", "--print-config"]) == 2
    assert "fine-tunes a trained policy: give --init-params" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["--help"])
    assert exit_info.value.code == 0
    assert "--resume" in capsys.readouterr().out


def test_chunked_population_equals_plain_vmap():
    def f(x, k):
        return {"y": jnp.sin(x).sum() + jax.random.normal(k)}

    xs = jnp.arange(64.0).reshape(16, 4)
    keys = jax.random.split(jax.random.PRNGKey(0), 16)
    plain = es_rollout.chunked_vmap(f, 0, 16)(xs, keys)
    chunked = es_rollout.chunked_vmap(f, 4, 16)(xs, keys)
    np.testing.assert_allclose(np.asarray(plain["y"]), np.asarray(chunked["y"]), rtol=1e-6)
    with pytest.raises(ValueError, match="multiple of chunk_size"):
        es_rollout.chunked_vmap(f, 5, 16)


def test_domain_randomization_changes_rollouts_and_stays_finite(env):
    cfg = _tiny_config(1)
    spec, theta0 = pol.make_policy_spec(env, jax.random.PRNGKey(0))
    strategy = es_train.make_strategy(cfg.train)
    ts = es_train.init_train_state(jax.random.PRNGKey(1), theta0, strategy)
    fitness = {}
    for flag in (False, True):
        fn = randomize.make_randomization_fn(cfg.env.randomize) if flag else None
        rollout = jax.jit(es_rollout.make_rollout_fn(env, spec.apply, 5, randomization_fn=fn))
        out = rollout(ts.es_state.mean, jax.random.PRNGKey(3))
        fitness[flag] = float(out.episode_return)
        assert np.isfinite(fitness[flag])
    assert fitness[True] != fitness[False]


def test_eval_reports_tracking_and_keeps_first_meeting_params(tmp_path):
    """The in-training evaluation measures the steady-state tracking error of every command;
    the first evaluation within `tracking_tolerance_mps` leaves its parameters and the
    time-to-walk in the summary (a tolerance nothing meets leaves neither)."""
    cfg = _tiny_config(2)
    override(cfg, {"train.tracking_tolerance_mps": 10.0})
    summary = runner.run(cfg, tmp_path / "loose", quiet=True)
    rows = [json.loads(x) for x in (tmp_path / "loose" / "metrics.jsonl").read_text().splitlines()]
    err = rows[-1]["eval/tracking_error_max_mps"]
    assert np.isfinite(err) and 0.0 < err < 10.0 and rows[-1]["eval/falls"] == 0
    assert rows[-1]["eval/meets_tracking"] == 1.0
    last = rows[-1]
    per_axis = (last["eval/tracking_error_max_vx_mps"], last["eval/tracking_error_max_vy_mps"])
    assert max(per_axis) == err
    assert last["eval/commands_within_tolerance"] == 2  # both of TINY's eval commands
    assert (last["eval/worst_command_vx_mps"], last["eval/worst_command_vy_mps"]) in {
        (0.0, 0.0),
        (0.5, 0.0),
    }
    line = format_progress(2, 2, last)
    assert "within tolerance" in line and "MEETS" in line
    first = summary["first_meets_tracking"]
    assert first["generation"] == 2 and first["env_steps"] == rows[-1]["training/env_steps"]
    snap, meta = load_params_portable(tmp_path / "loose" / runner.FIRST_TRACKING_PARAMS)
    assert snap.shape == (5069,) and meta["generation"] == 2

    # TINY's own tolerance, 0.1 m/s, which two generations from the nominal gait do not meet
    # (and whose compiled evaluation the other tiny runs of this file share)
    strict = _tiny_config(2)
    summary = runner.run(strict, tmp_path / "strict", quiet=True)
    rows = [json.loads(x) for x in (tmp_path / "strict" / "metrics.jsonl").read_text().splitlines()]
    assert rows[-1]["eval/tracking_error_max_mps"] > strict.train.tracking_tolerance_mps
    assert rows[-1]["eval/meets_tracking"] == 0.0
    assert summary["first_meets_tracking"] is None
    assert not (tmp_path / "strict" / runner.FIRST_TRACKING_PARAMS).exists()


def test_member_episode_keys_pair_members_share_and_pairs_differ():
    key = jax.random.PRNGKey(3)
    pop, episodes = 8, 2
    pair_of_member = jnp.arange(pop) % (pop // 2)
    gen = np.asarray(es_generation.member_episode_keys(key, pair_of_member, episodes, "generation"))
    pair = np.asarray(es_generation.member_episode_keys(key, pair_of_member, episodes, "pair"))
    assert gen.shape == pair.shape == (pop * episodes, 2)
    gen, pair = gen.reshape(pop, episodes, 2), pair.reshape(pop, episodes, 2)
    assert all(np.array_equal(gen[0], gen[m]) for m in range(pop))
    assert not np.array_equal(gen[0, 0], gen[0, 1])  # a member's episodes differ
    for j in range(pop // 2):
        assert np.array_equal(pair[j], pair[j + pop // 2])  # antithetic partners share
    assert len({pair[j].tobytes() for j in range(pop // 2)}) == pop // 2  # pairs differ
    # A device holding pairs 2..3 gets the keys the single-device layout gives them.
    own = jnp.array([2, 3])
    local = np.asarray(
        es_generation.member_episode_keys(key, jnp.concatenate([own, own]), episodes, "pair")
    ).reshape(4, episodes, 2)
    np.testing.assert_array_equal(local, pair[[2, 3, 6, 7]])
    with pytest.raises(ValueError, match="episode_keys"):
        es_generation.member_episode_keys(key, pair_of_member, episodes, "member")


def test_pair_episode_keys_give_pairs_different_tasks():
    """With σ tiny, members differ only by their episodes: one task per generation gives
    (nearly) equal fitness, one task per pair spreads it. A point mass whose reset draws its
    start from the episode key: the key layout is the trainer's, not the env's (a domain
    randomisation draws from the same key, `es.rollout`), and the Cassie generation compiles
    in about a minute for each mode."""
    from toy import point_mass_env_and_spec

    env, make_spec = point_mass_env_and_spec()
    spreads = {}
    for mode in ("generation", "pair"):
        cfg = _tiny_config(1)
        override(cfg, {"train.sigma": 1e-6, "train.episode_keys": mode, "train.eval_every": 0})
        override(cfg, {"train.domain_randomization": True})
        assert cfg.env.randomize.enabled  # the old key, moved (the point mass has no model)
        _, _, history = es_train.train(env, cfg.train, make_policy_spec=make_spec)
        spreads[mode] = history[0]["es/fitness_max"] - history[0]["es/fitness_min"]
    assert spreads["generation"] < 1e-3
    assert spreads["pair"] > 100 * max(spreads["generation"], 1e-6)


def test_runs_from_before_added_keys_still_resume():
    """A checkpoint whose config predates `train.episode_keys` and `train.init_params` has the
    fingerprint of today's config at the old behaviour ("generation", ""), not of others."""
    now = build_config("paper_stage1", []).to_dict()
    before = json.loads(json.dumps(now))
    before["train"].pop("episode_keys")
    before["train"].pop("init_params")
    now["train"]["episode_keys"] = "generation"
    assert fingerprint.fingerprinted(before) == fingerprint.fingerprinted(now)
    now["train"]["episode_keys"] = "pair"
    assert fingerprint.fingerprinted(before) != fingerprint.fingerprinted(now)
    now["train"]["episode_keys"] = "generation"
    now["train"]["init_params"] = "experiments/paper_h100_mirror_5min/params.npz"
    assert fingerprint.fingerprinted(before) != fingerprint.fingerprinted(now)
    assert build_config("paper_stage1", []).train.episode_keys == "pair"


def test_init_params_starts_es_from_a_shipped_policy(tmp_path, capsys):
    shipped = Path(__file__).resolve().parents[1] / "experiments/paper_h100_mirror_5min/params.npz"
    start, _ = load_params_portable(shipped, expected_dim=5069)
    cfg = _tiny_config(1)
    env = CassieWalk(cfg.env)
    override(cfg, {"train.init_params": str(shipped)})
    _, params, _ = es_train.train(
        env, cfg.train, init_params=start, randomization_fn=None, make_eval_fn=EVAL_FN
    )
    _, nominal = pol.make_policy_spec(env, jax.random.PRNGKey(int(cfg.train.seed)))
    # One Adam step moves each parameter by about the learning rate, not back to nominal.
    assert np.max(np.abs(np.asarray(params) - start)) < 0.05
    assert np.max(np.abs(np.asarray(params) - np.asarray(nominal))) > 1.0

    # Run through the CLI's run(), the summary counts the shipped policy's own training.
    summary = runner.run(cfg, tmp_path / "finetune", quiet=True)
    stage = summary["pretraining"]["stages"][-1]
    assert stage["run_dir"].endswith("paper_h100_mirror_5min") and stage["generation"] == 52
    assert summary["total_train_wall_time_s"] == pytest.approx(
        293.239935516 + summary["train_wall_time_s"]
    )
    assert summary["total_train_samples"] == 159744000.0 + summary["train_samples"]

    wrong = tmp_path / "wrong.npz"
    np.savez(wrong, params=np.zeros(7, np.float32), meta_json=np.array("{}"))
    override(cfg, {"train.init_params": str(wrong)})
    with pytest.raises(ValueError, match=r"shape \(7,\), expected \(5069,\)"):
        runner.run(cfg, tmp_path / "wrong", quiet=True)
    assert not (tmp_path / "wrong").exists()  # found before the run directory was made
    code = cli.main(["--init-params", str(tmp_path / "missing.npz"), "--print-config"])
    assert code == 2 and "no parameter file" in capsys.readouterr().err


def test_paper_tracking_preset_is_paper_with_the_tracking_changes(capsys):
    """Stage 2 of the GPU recipe differs from stage 1 only where its comment says."""
    shipped = Path(__file__).resolve().parents[1] / "experiments/paper_h100_mirror_5min/params.npz"
    configs = {}
    for preset, extra in (
        ("paper_stage1", []),
        ("paper_tracking", ["--init-params", str(shipped)]),
    ):
        assert cli.main(["--preset", preset, "--print-config", *extra]) == 0
        out = capsys.readouterr().out
        configs[preset] = flatten(json.loads(out[out.index("{") :]))
    changed = {
        k
        for k in configs["paper_stage1"]
        if configs["paper_stage1"][k] != configs["paper_tracking"][k]
    }
    assert changed == {
        "train.num_generations",
        "train.episode_length_ticks",
        "env.command.resample_times_s",
        "env.reward.velocity_sigma_mps",
        "train.init_params",
    }
    assert configs["paper_tracking"]["env.reward.velocity_sigma_mps"] == 0.12

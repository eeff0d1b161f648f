"""The ES generation over a mesh of 4 (forced host) CPU devices, and over a mesh of 1,
equals the textbook one-device generation (ask -> vmap rollout -> tell, no mesh).

XLA's host device count is fixed when JAX initialises, so the comparison runs in a
subprocess: this file, run as a script (``python tests/test_distributed.py``), builds a tiny
config, runs 2 generations of the reference and 2 of `make_generation_fn` over 4 and over 1
devices from the same TrainState, and prints the differences as JSON.

The env is a point mass (`toy.point_mass_env_and_spec`), not Cassie: the mesh, the
all-gather of fitness, the all-reduce of the gradient and the checkpoint of a sharded state
do not depend on the env, and four compilations of the Cassie generation (the reference,
two meshes, the trainer) cost over three minutes of a cold 2-core CI machine, these four
about ten seconds. The Cassie generation itself runs on the one-device mesh in tests/test_train.py.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NUM_DEVICES = 4
POPULATION, EPISODE_TICKS = 8, 20
# Not bit-identical (see hzd_mjx/es/generation.py): the gradient is one [H] @ [H, D] product
# on one device and 4 partial products added by the psum on 4 (another summation order); XLA
# fuses mean +- sigma * noise differently in the two programs (FMA or not); the vmapped rollout
# is compiled for 8 members there and 2 here, and its kernels round differently. Measured:
# returns ~1e-7 relative, means 3e-8 absolute after 2 generations (Adam steps are ~lr * sign(g),
# so rounding in g stays at rounding size in the parameters).
PARAM_ATOL = 1e-6
METRIC_RTOL = 1e-5


def _compare(ref: tuple, other: tuple) -> dict:
    (ts_a, means_a, metrics_a), (ts_b, means_b, metrics_b) = ref, other
    import numpy as np

    def rel(a, b, keys):
        return max(abs(a[k] - b[k]) / max(abs(a[k]), 1e-12) for k in keys)

    fit = ("es/fitness_mean", "es/fitness_max", "es/fitness_min")
    return {
        "same_metric_keys": all(
            set(a) == set(b) for a, b in zip(metrics_a, metrics_b, strict=True)
        ),
        "mean_abs_diff": [
            float(np.max(np.abs(a - b))) for a, b in zip(means_a, means_b, strict=True)
        ],
        "mean_bitwise_equal": [
            bool(np.array_equal(a, b)) for a, b in zip(means_a, means_b, strict=True)
        ],
        "metric_rel_diff": [rel(a, b, a) for a, b in zip(metrics_a, metrics_b, strict=True)],
        "fitness_rel_diff": [rel(a, b, fit) for a, b in zip(metrics_a, metrics_b, strict=True)],
        "differing_metrics": [
            sorted(k for k in a if a[k] != b[k]) for a, b in zip(metrics_a, metrics_b, strict=True)
        ],
        "key_equal": bool(np.array_equal(np.asarray(ts_a.key), np.asarray(ts_b.key))),
        "generation": [int(ts_a.generation), int(ts_b.generation)],
    }


def _reference_generation_fn(env, spec, strategy, cfg):
    """The one-device generation without a mesh: ask, vmap rollout, tell."""
    import jax
    import jax.numpy as jnp

    from hzd_mjx.es import generation as es_gen
    from hzd_mjx.es.rollout import chunked_vmap, make_rollout_fn

    pop, episodes = int(cfg.population_size), int(cfg.episodes_per_member)
    rollout = make_rollout_fn(env, spec.apply, int(cfg.episode_length_ticks))
    batched = chunked_vmap(rollout, int(cfg.chunk_size), pop * episodes)

    def generation(ts):
        key, k_ask, k_env = jax.random.split(ts.key, 3)
        population, noise = strategy.ask(k_ask, ts.es_state)
        members = jnp.repeat(population, episodes, axis=0)
        pair_of_member = jnp.arange(pop) % (pop // 2)
        keys = es_gen.member_episode_keys(k_env, pair_of_member, episodes, str(cfg.episode_keys))
        records = es_gen.member_records(batched(members, keys))
        fitness = records["return"].reshape(pop, episodes).mean(axis=1)
        es_state, es_metrics = strategy.tell(ts.es_state, noise, fitness)
        new = ts.replace(es_state=es_state, key=key, generation=ts.generation + 1)
        return new, es_gen.generation_metrics(es_metrics, records)

    return generation


def _check(num_generations: int = 2) -> dict:
    """Runs in the subprocess (XLA_FLAGS already forces NUM_DEVICES host devices)."""
    import tempfile

    import jax
    import numpy as np

    cache = os.environ.get("HZD_MJX_JAX_CACHE", os.path.expanduser("~/.cache/hzd_mjx/jax"))
    jax.config.update("jax_compilation_cache_dir", cache)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)

    from hzd_mjx.es import distributed as dist
    from hzd_mjx.es import train as es_train
    from hzd_mjx.es.generation import make_generation_fn
    from hzd_mjx.runs.checkpoint import CheckpointManager

    train = es_train.default_config()
    train.population_size = POPULATION
    train.episode_length_ticks = EPISODE_TICKS
    train.sigma, train.learning_rate, train.eval_every = 0.5, 0.05, 0
    from toy import point_mass_env_and_spec

    env, make_spec = point_mass_env_and_spec()
    spec, theta0 = make_spec(env, jax.random.PRNGKey(int(train.seed)))
    strategy = es_train.make_strategy(train)
    ts0 = es_train.init_train_state(jax.random.PRNGKey(1), theta0, strategy)
    result: dict = {"num_devices": len(jax.devices())}

    try:
        bad = train.copy_and_resolve_references()
        bad.population_size = 6
        make_generation_fn(env, spec.apply, es_train.make_strategy(bad), bad, dist.make_mesh())
        result["value_error"] = None
    except ValueError as e:
        result["value_error"] = str(e)

    def run(compiled, ts):
        means, metrics = [], []
        for _ in range(num_generations):
            ts, m = compiled(ts)
            means.append(np.asarray(ts.es_state.mean))
            metrics.append({k: float(np.asarray(v)) for k, v in m.items()})
        return ts, means, metrics

    single = jax.jit(_reference_generation_fn(env, spec, strategy, train))
    ref = run(single.lower(ts0).compile(), ts0)

    for n in (NUM_DEVICES, 1):
        mesh = dist.make_mesh(jax.devices()[:n])
        gen = make_generation_fn(env, spec.apply, strategy, train, mesh)
        ts_in = dist.replicate(ts0, mesh)
        compiled = jax.jit(gen).lower(ts_in).compile()
        out = run(compiled, ts_in)
        hlo = compiled.as_text()
        result[f"devices_{n}"] = {
            "mesh_devices": int(mesh.devices.size),
            "output_devices": len(out[0].es_state.mean.sharding.device_set),
            "hlo_has_all_gather": "all-gather" in hlo,
            "hlo_has_all_reduce": "all-reduce" in hlo,
            **_compare(ref, out),
        }
    # The trainer itself spreads the population over every device it sees, and host copies
    # of its replicated state checkpoint and restore onto the mesh.
    train_cfg = train.copy_and_resolve_references()
    train_cfg.num_generations = 1
    trainer = es_train.make_trainer(env, train_cfg, make_policy_spec=make_spec)
    ts, _ = trainer.generation(trainer.init())
    params = ts.es_state.mean
    with tempfile.TemporaryDirectory() as tmp:
        with CheckpointManager(os.path.join(tmp, "checkpoints"), max_to_keep=3) as manager:
            host = dist.host_copy(ts)
            manager.save(int(ts.generation), host, {})
            restored, _ = manager.restore(target=host)
        back = trainer.replicate(restored)
        result["train_sharded"] = {
            "params_devices": len(params.sharding.device_set),
            "finite": bool(np.all(np.isfinite(np.asarray(params)))),
            "generations": int(ts.generation),
            "checkpoints": sorted(os.listdir(os.path.join(tmp, "checkpoints"))),
            "restored_devices": len(back.es_state.mean.sharding.device_set),
            "restored_equal": bool(
                np.array_equal(np.asarray(back.es_state.mean), np.asarray(params))
            ),
        }
    return result


@pytest.fixture(scope="module")
def check_result():
    env = dict(os.environ)
    env["XLA_FLAGS"] = (
        env.get("XLA_FLAGS", "") + f" --xla_force_host_platform_device_count={NUM_DEVICES}"
    ).strip()
    env["JAX_PLATFORMS"] = "cpu"
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    proc = subprocess.run(
        [sys.executable, str(Path(__file__).resolve())],
        env=env,
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=540,
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _assert_close(r: dict) -> None:
    assert r["same_metric_keys"] and r["key_equal"] and r["generation"] == [2, 2], r
    assert max(r["mean_abs_diff"]) <= PARAM_ATOL, r
    assert max(r["metric_rel_diff"]) <= METRIC_RTOL, r


@pytest.mark.timeout(600)
def test_sharded_generation_over_4_devices_matches_single_device(check_result):
    assert check_result["num_devices"] == NUM_DEVICES
    r = check_result[f"devices_{NUM_DEVICES}"]
    assert r["mesh_devices"] == NUM_DEVICES and r["output_devices"] == NUM_DEVICES
    # The population really is split: the program gathers fitness and all-reduces the gradient.
    assert r["hlo_has_all_gather"] and r["hlo_has_all_reduce"]
    _assert_close(r)


@pytest.mark.timeout(600)
def test_sharded_generation_on_1_device_matches_single_device(check_result):
    r = check_result["devices_1"]
    assert r["mesh_devices"] == 1 and r["output_devices"] == 1
    _assert_close(r)


@pytest.mark.timeout(600)
def test_population_not_divisible_by_twice_the_devices(check_result):
    from hzd_mjx.es import distributed as dist

    msg = check_result["value_error"]
    assert msg is not None and "6" in msg and "4 devices" in msg
    with pytest.raises(ValueError, match=r"population_size 10 .*\(2 devices"):
        dist.check_population(10, 2)
    assert dist.check_population(16, 4) == 2


def test_member_layout_covers_the_population_once():
    from hzd_mjx.es import distributed as dist

    members = [dist.device_member_indices(d, 16, 4) for d in range(4)]
    assert members[1].tolist() == [2, 3, 10, 11]
    assert sorted(i for m in members for i in m.tolist()) == list(range(16))


def test_initialize_distributed_is_a_noop_without_settings(monkeypatch):
    from hzd_mjx.es import distributed as dist

    for name in (dist.ENV_COORDINATOR, dist.ENV_NUM_PROCESSES, dist.ENV_PROCESS_ID):
        monkeypatch.delenv(name, raising=False)
    assert dist.initialize_distributed() is False
    assert dist.is_primary_process()


if __name__ == "__main__":
    print(json.dumps(_check()), flush=True)


def test_trainer_shards_over_all_devices_and_checkpoints(check_result):
    r = check_result["train_sharded"]
    assert r["params_devices"] == NUM_DEVICES
    assert r["finite"] and r["generations"] == 1
    assert r["checkpoints"] == ["1"]
    assert r["restored_devices"] == NUM_DEVICES and r["restored_equal"]

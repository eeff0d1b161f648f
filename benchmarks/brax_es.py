"""Brax's own ES trainer (`brax.training.agents.es.train`) on our `CassieWalk` env.

The env runs with action_range='symmetric' for Brax's tanh actions and a (32, 32, 32, 32)
MLP. Brax's `population_size` counts antithetic pairs, so it gets population / 2 pairs =
as many rollouts as ours. Its samples/s is the median of the `training/sps` it reports per
epoch (env steps of one epoch / that epoch's wall time), × the env's substeps per tick,
over epochs 3.. : Brax compiles its epoch twice (the state its first epoch returns carries
a mesh sharding the initial state lacks, so the second call retraces). Its untimed
between-epoch evaluation runs on a physics-free stand-in env. Part of `benchmarks.compare`.
"""

import functools
import statistics
import time

#: Leading Brax ES epochs left out of its samples/s: both include a compilation.
BRAX_WARMUP_EPOCHS = 2
HIDDEN_LAYER_SIZES = (32,) * 4


def _null_env(env):
    """Stand-in for Brax's between-epoch evaluation (untimed): the sizes of `env`, no
    physics, so its evaluator compiles in a second instead of unrolling MJX twice more."""
    import jax.numpy as jnp
    from brax.envs.base import Env, State

    class _NullEnv(Env):
        observation_size = property(lambda self: env.observation_size)
        action_size = property(lambda self: env.action_size)
        backend = property(lambda self: "null")

        def reset(self, rng):
            zero = jnp.zeros(())
            return State(None, jnp.zeros(env.observation_size), zero, zero, {}, {})

        def step(self, state, action):
            return state.replace(reward=0.0 * jnp.sum(action))

    return _NullEnv()


class _Enough(Exception):
    """Raised by the progress callback to stop Brax's loop after the epochs wanted."""


def _progress_recorder(records: list, epochs: int):
    def progress(num_steps, metrics):
        if "training/sps" not in metrics:  # the evaluation before the first epoch
            return
        records.append(
            {
                "num_env_steps": int(num_steps),
                "sps": float(metrics["training/sps"]),
                "walltime_s": float(metrics["training/walltime"]),
            }
        )
        if len(records) >= epochs:
            raise _Enough

    return progress


def _run_brax_es(env, factory, pairs: int, ticks: int, epochs: int, eval_envs: int) -> list:
    """Brax ES for `epochs` epochs; its per-epoch progress records."""
    from brax.training.agents.es import train as brax_es

    records = []
    num_envs = 2 * pairs
    # Every epoch adds at least num_envs counted steps (all envs are alive at tick 0), so
    # evaluations every num_envs steps call progress_fn after every epoch; _Enough stops
    # the loop after `epochs` epochs even if falls make epochs count fewer steps.
    try:
        brax_es.train(
            environment=env,
            num_timesteps=epochs * num_envs * ticks,
            episode_length=ticks,
            population_size=pairs,
            num_evals=epochs * ticks + 1,
            num_eval_envs=eval_envs,
            network_factory=factory,
            progress_fn=_progress_recorder(records, epochs),
            eval_env=_null_env(env),
            seed=0,
        )
    except _Enough:
        pass
    if len(records) <= BRAX_WARMUP_EPOCHS:
        raise RuntimeError(
            f"Brax ES reported {len(records)} epochs; need more than {BRAX_WARMUP_EPOCHS}"
        )
    return records


def brax_es_sps(population: int, ticks: int, epochs: int, eval_envs: int = 16) -> dict:
    """Brax's ES trainer on `CassieWalk` for `epochs` epochs; steps/s from its own metrics."""
    import jax
    from brax.training.agents.es import networks as es_networks

    from benchmarks.common import peak_memory_bytes
    from hzd_mjx.cassie.env import make_env

    env = make_env({"action_range": "symmetric"})
    pairs = population // 2
    num_envs = 2 * pairs
    factory = functools.partial(es_networks.make_es_networks, hidden_layer_sizes=HIDDEN_LAYER_SIZES)
    net = factory(observation_size=env.observation_size, action_size=env.action_size)
    n_params = sum(x.size for x in jax.tree.leaves(net.policy_network.init(jax.random.PRNGKey(0))))
    t0 = time.perf_counter()
    records = _run_brax_es(env, factory, pairs, ticks, epochs, eval_envs)
    total_s = time.perf_counter() - t0
    env_sps = statistics.median(r["sps"] for r in records[BRAX_WARMUP_EPOCHS:])
    return {
        "population_size_pairs": pairs,
        "rollouts_per_epoch": num_envs,
        "episode_length_ticks": ticks,
        "substeps_per_tick": env.n_substeps,
        "hidden_layer_sizes": list(HIDDEN_LAYER_SIZES),
        "policy_params": int(n_params),
        "epochs": len(records),
        "per_epoch": records,
        "warmup_epochs_s": [num_envs * ticks / r["sps"] for r in records[:BRAX_WARMUP_EPOCHS]],
        "epoch_s": num_envs * ticks / env_sps,
        "train_call_s": total_s,
        "peak_gpu_memory_bytes_so_far": peak_memory_bytes(),
        "env_steps_per_s": env_sps,
        "physics_steps_per_s": env_sps * env.n_substeps,
        "sim_seconds_per_wall_second": env_sps * env.dt,
        "evaluation": "Brax's per-epoch evaluation ran on a physics-free stand-in env",
        "timing": (
            "median of Brax's training/sps (num_envs * episode_length / epoch wall time, "
            "around the jitted epoch and a block on its metrics) over epochs 3.., x substeps; "
            "epochs 1 and 2 compile (the second retraces on the sharded state the first "
            "returns)"
        ),
    }

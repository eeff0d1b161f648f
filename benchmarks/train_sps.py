"""Throughput of a whole ES generation against raw MJX physics at the same batch.

    python -m benchmarks.train_sps --populations 256 1024 4096 --ticks 50

For each population P, in the same process: (1) raw `mjx.step` of the training model at
batch P for as many physics steps as one episode has; (2) one jitted ES generation
(ask, P rollouts of `--ticks` control ticks with the HZD controller and the policy at
every tick, tell). Reports physics steps/s, policy steps/s, simulated seconds per wall
second, and the ratio trainer / raw (1.0 = the controller, policy and ES cost nothing).
"""

import argparse

import jax

from benchmarks.common import peak_memory_bytes, timed, write_results
from benchmarks.physics_sps import raw_mjx_sps
from hzd_mjx.cassie.env import make_env
from hzd_mjx.es import train as es_train


def generation_sps(env, population: int, ticks: int) -> dict:
    cfg = es_train.default_config()
    cfg.population_size = population
    cfg.episode_length_ticks = ticks
    spec, theta0 = es_train.make_policy_spec(env, jax.random.PRNGKey(0))
    strategy = es_train.make_strategy(cfg)
    ts = es_train.init_train_state(jax.random.PRNGKey(1), theta0, strategy)
    gen = jax.jit(es_train.make_generation_fn(env, spec, strategy, cfg))
    compile_s, run_s, (_, metrics) = timed(gen, ts)
    steps = population * ticks * env.n_substeps
    return {
        "population": population,
        "ticks": ticks,
        "substeps_per_tick": env.n_substeps,
        "compile_s": compile_s,
        "generation_s": run_s,
        "physics_steps_per_s": steps / run_s,
        "policy_steps_per_s": population * ticks / run_s,
        "sim_seconds_per_wall_second": population * ticks * env.dt / run_s,
        "fall_rate": float(metrics["training/fall_rate"]),
        "peak_gpu_memory_bytes": peak_memory_bytes(),
    }


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--populations", type=int, nargs="+", default=[256, 1024, 4096])
    parser.add_argument("--ticks", type=int, default=50, help="control ticks per episode")
    args = parser.parse_args()
    env = make_env()
    rows = []
    for p in args.populations:
        raw = raw_mjx_sps(env.mj_model, p, args.ticks * env.n_substeps)
        ours = generation_sps(env, p, args.ticks)
        ours["raw_physics_steps_per_s"] = raw["physics_steps_per_s"]
        ours["ratio_to_raw"] = ours["physics_steps_per_s"] / raw["physics_steps_per_s"]
        ours["raw"] = raw
        rows.append(ours)
        print(
            f"P {p:6d}: trainer {ours['physics_steps_per_s'] / 1e6:6.3f} M physics steps/s "
            f"({ours['policy_steps_per_s'] / 1e3:7.1f} K policy steps/s, "
            f"{ours['sim_seconds_per_wall_second']:8.0f} sim s/s), "
            f"raw {raw['physics_steps_per_s'] / 1e6:6.3f} M, "
            f"ratio {ours['ratio_to_raw']:.2f} (compile {ours['compile_s']:.0f} s)",
            flush=True,
        )
    best = max(rows, key=lambda r: r["physics_steps_per_s"])
    line = (
        f"ES generation {best['physics_steps_per_s'] / 1e6:.2f} M physics steps/s at population "
        f"{best['population']} = {best['ratio_to_raw']:.2f} x raw MJX at the same batch; ratios "
        + ", ".join(f"P{r['population']}: {r['ratio_to_raw']:.2f}" for r in rows)
    )
    write_results("train_sps", {"rows": rows}, line)


if __name__ == "__main__":
    main()

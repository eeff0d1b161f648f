"""Our ES trainer against raw MJX, Brax's own ES trainer and the paper's CPU setting.

    python -m benchmarks.compare --population 1024 --ticks 25

All in one process on one machine, samples = physics steps:

1. raw MJX: `jit(vmap(scan(mjx.step)))` of the training model at batch = population, as
   many physics steps per call as one episode has (ticks × substeps), zero torque;
2. our ES generation (`hzd_mjx.es.train`) at the same population: ask, population
   rollouts of `--ticks` control ticks with the HZD controller every substep, tell;
3. Brax's ES trainer (`brax.training.agents.es.train`) on the same `CassieWalk` env
   (action_range='symmetric' for its tanh actions) with a (32, 32, 32, 32) MLP; Brax's
   `population_size` counts antithetic pairs, so it gets population / 2 pairs = as many
   rollouts as ours. Its samples/s is the median of the `training/sps` it reports per
   epoch (env steps of one epoch / that epoch's wall time), × the env's substeps per
   tick, over epochs 3.. : Brax compiles its epoch twice (the state its first epoch
   returns carries a mesh sharding the initial state lacks, so the second call retraces).
   Its untimed between-epoch evaluation runs on a physics-free stand-in env;
4. the paper's setting: C MuJoCo (`mujoco.mj_step`) on the full-fidelity 2 kHz model, one
   process per CPU core, each simulating `--cpu-seconds` of episodes of `--ticks` ticks
   from the home keyframe (reset at episode end or on a fall) under a numpy joint-PD hold
   of the home pose (`--cpu-controller none`: zero torque).

Steps of models with different timesteps compare as simulated seconds per wall second.
`--populations` and `--horizons` add sweeps of (1) and (2) with plots. Results go to
benchmarks/results/compare-*.json and a table in benchmarks/RESULTS.md.
"""

import argparse
import functools
import os
import statistics
import time
from datetime import datetime

import numpy as np

# Joint-PD gains of the CPU hold (joint side, N·m/rad and N·m·s/rad), per leg motor order
# hip roll, hip yaw, hip pitch, knee, foot. Standing is unstable, so an episode ends on a fall.
_PD_KP = np.array([800.0, 400.0, 600.0, 800.0, 100.0] * 2)
_PD_KD = 0.05 * _PD_KP
#: Leading Brax ES epochs left out of its samples/s: both include a compilation.
_BRAX_WARMUP_EPOCHS = 2


# ----------------------------------------------------------------- C MuJoCo on CPU cores
def _cpu_worker(index, sim_seconds, episode_s, min_height_m, controller, barrier, queue):
    """One process: load the full model, wait for all, step `sim_seconds` of episodes."""
    try:
        import mujoco

        from hzd_mjx.cassie import constants as c

        model = mujoco.MjModel.from_xml_path(str(c.FULL_MODEL_XML))
        data = mujoco.MjData(model)
        key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, c.HOME_KEYFRAME)
        dt = float(model.opt.timestep)
        n_steps = int(round(sim_seconds / dt))
        episode_steps = max(1, int(round(episode_s / dt)))
        q_home = model.key_qpos[key][c.MOTOR_QPOS_IDX].copy()
        qi, vi = c.MOTOR_QPOS_IDX, c.MOTOR_QVEL_IDX
        inv_gear, lim = 1.0 / c.MOTOR_GEAR, c.MOTOR_CTRL_LIMIT
        pd = controller == "pd"
        mujoco.mj_resetDataKeyframe(model, data, key)
        barrier.wait(timeout=600)
        physics_s, falls, episodes, k = 0.0, 0, 1, 0
        start = time.perf_counter()
        for _ in range(n_steps):
            if pd:
                tau = _PD_KP * (q_home - data.qpos[qi]) - _PD_KD * data.qvel[vi]
                np.clip(tau * inv_gear, -lim, lim, out=data.ctrl)
            t0 = time.perf_counter()
            mujoco.mj_step(model, data)
            physics_s += time.perf_counter() - t0
            k += 1
            fell = data.qpos[2] < min_height_m
            if k == episode_steps or fell:
                falls += int(fell)
                episodes += 1
                k = 0
                mujoco.mj_resetDataKeyframe(model, data, key)
        end = time.perf_counter()
        queue.put(
            {
                "index": index,
                "steps": n_steps,
                "start": start,
                "end": end,
                "physics_s": physics_s,
                "episodes": episodes,
                "falls": falls,
                "timestep_s": dt,
            }
        )
    except Exception as err:  # noqa: BLE001 - reported to the parent, which raises
        barrier.abort()
        queue.put({"index": index, "error": f"{type(err).__name__}: {err}"})


def c_mujoco_cpu_sps(
    cores: int, sim_seconds: float, episode_s: float, min_height_m: float, controller: str
) -> dict:
    """Total C MuJoCo physics steps/s of `cores` processes stepping at once (spawned, so no
    JAX state is forked; model loading is outside the timed window)."""
    import multiprocessing as mp

    ctx = mp.get_context("spawn")
    barrier, queue = ctx.Barrier(cores), ctx.Queue()
    procs = [
        ctx.Process(
            target=_cpu_worker,
            args=(i, sim_seconds, episode_s, min_height_m, controller, barrier, queue),
            daemon=True,
        )
        for i in range(cores)
    ]
    for p in procs:
        p.start()
    results = [queue.get(timeout=3600) for _ in procs]
    for p in procs:
        p.join()
    errors = [r["error"] for r in results if "error" in r]
    if errors:
        raise RuntimeError(f"C MuJoCo worker failed: {errors[0]}")
    steps = sum(r["steps"] for r in results)
    wall = max(r["end"] for r in results) - min(r["start"] for r in results)
    dt = results[0]["timestep_s"]
    per_core = [r["steps"] / (r["end"] - r["start"]) for r in results]
    sps = steps / wall
    return {
        "model": "full",
        "timestep_s": dt,
        "cores": cores,
        "os_cpu_count": os.cpu_count(),
        "controller": (
            "numpy joint-PD hold of the home pose, every physics step"
            if controller == "pd"
            else "none (zero torque)"
        ),
        "episode_s": episode_s,
        "sim_seconds_per_worker": sim_seconds,
        "total_steps": steps,
        "wall_s": wall,
        "physics_steps_per_s": sps,
        "sim_seconds_per_wall_second": sps * dt,
        "per_core_steps_per_s_mean": statistics.fmean(per_core),
        "per_core_steps_per_s_min": min(per_core),
        "mj_step_only_steps_per_s": steps / sum(r["physics_s"] for r in results) * cores,
        "episodes": sum(r["episodes"] for r in results),
        "falls": sum(r["falls"] for r in results),
    }


# ------------------------------------------------------------------------- Brax's ES
def brax_es_sps(population: int, ticks: int, epochs: int, eval_envs: int = 16) -> dict:
    """Brax's ES trainer on `CassieWalk` for `epochs` epochs; steps/s from its own metrics."""
    import jax
    import jax.numpy as jnp
    from brax.envs.base import Env, State
    from brax.training.agents.es import networks as es_networks
    from brax.training.agents.es import train as brax_es

    from benchmarks.common import peak_memory_bytes
    from hzd_mjx.cassie.env import make_env

    class _NullEnv(Env):
        """Stand-in for Brax's between-epoch evaluation (untimed): same sizes, no physics,
        so its evaluator compiles in a second instead of unrolling MJX twice more."""

        observation_size = property(lambda self: env.observation_size)
        action_size = property(lambda self: env.action_size)
        backend = property(lambda self: "null")

        def reset(self, rng):
            zero = jnp.zeros(())
            return State(None, jnp.zeros(env.observation_size), zero, zero, {}, {})

        def step(self, state, action):
            return state.replace(reward=0.0 * jnp.sum(action))

    env = make_env({"action_range": "symmetric"})
    pairs = population // 2
    num_envs = 2 * pairs
    hidden = (32,) * 4
    factory = functools.partial(es_networks.make_es_networks, hidden_layer_sizes=hidden)
    net = factory(observation_size=env.observation_size, action_size=env.action_size)
    n_params = sum(x.size for x in jax.tree.leaves(net.policy_network.init(jax.random.PRNGKey(0))))
    records = []

    class _Enough(Exception):
        pass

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

    # Every epoch adds at least num_envs counted steps (all envs are alive at tick 0), so
    # evaluations every num_envs steps call progress_fn after every epoch; _Enough stops
    # the loop after `epochs` epochs even if falls make epochs count fewer steps.
    t0 = time.perf_counter()
    try:
        brax_es.train(
            environment=env,
            num_timesteps=epochs * num_envs * ticks,
            episode_length=ticks,
            population_size=pairs,
            num_evals=epochs * ticks + 1,
            num_eval_envs=eval_envs,
            network_factory=factory,
            progress_fn=progress,
            eval_env=_NullEnv(),
            seed=0,
        )
    except _Enough:
        pass
    total_s = time.perf_counter() - t0
    if len(records) <= _BRAX_WARMUP_EPOCHS:
        raise RuntimeError(
            f"Brax ES reported {len(records)} epochs; need more than {_BRAX_WARMUP_EPOCHS}"
        )
    steady = records[_BRAX_WARMUP_EPOCHS:]
    env_sps = statistics.median(r["sps"] for r in steady)
    sps = env_sps * env.n_substeps
    return {
        "population_size_pairs": pairs,
        "rollouts_per_epoch": num_envs,
        "episode_length_ticks": ticks,
        "substeps_per_tick": env.n_substeps,
        "hidden_layer_sizes": list(hidden),
        "policy_params": int(n_params),
        "epochs": len(records),
        "per_epoch": records,
        "warmup_epochs_s": [num_envs * ticks / r["sps"] for r in records[:_BRAX_WARMUP_EPOCHS]],
        "epoch_s": num_envs * ticks / env_sps,
        "train_call_s": total_s,
        "peak_gpu_memory_bytes_so_far": peak_memory_bytes(),
        "env_steps_per_s": env_sps,
        "physics_steps_per_s": sps,
        "sim_seconds_per_wall_second": env_sps * env.dt,
        "evaluation": "Brax's per-epoch evaluation ran on a physics-free stand-in env",
        "timing": (
            "median of Brax's training/sps (num_envs * episode_length / epoch wall time, "
            "around the jitted epoch and a block on its metrics) over epochs 3.., x substeps; "
            "epochs 1 and 2 compile (the second retraces on the sharded state the first "
            "returns)"
        ),
    }


# -------------------------------------------------------------------------- sweeps
def _ours_and_raw(env, population: int, ticks: int) -> dict:
    from benchmarks.common import peak_memory_bytes
    from benchmarks.physics_sps import raw_mjx_sps
    from benchmarks.train_sps import generation_sps

    before = peak_memory_bytes()
    raw = raw_mjx_sps(env.mj_model, population, ticks * env.n_substeps)
    ours = generation_sps(env, population, ticks)
    peak = peak_memory_bytes()
    return {
        "population": population,
        "ticks": ticks,
        "raw_mjx_sps": raw["physics_steps_per_s"],
        "hzd_mjx_sps": ours["physics_steps_per_s"],
        "ratio_to_raw": ours["physics_steps_per_s"] / raw["physics_steps_per_s"],
        "raw_mjx_sim_s_per_s": raw["sim_seconds_per_wall_second"],
        "hzd_mjx_sim_s_per_s": ours["sim_seconds_per_wall_second"],
        # The device's peak stat is a process-lifetime maximum: it belongs to this
        # measurement only when the measurement raised it.
        "peak_gpu_memory_bytes": peak,
        "peak_gpu_memory_is_this_measurement": peak is not None and peak > (before or 0),
        "raw": raw,
        "ours": ours,
    }


def _plot(rows, x_key: str, xlabel: str, title: str, path, log_y: bool) -> str | None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as err:
        return f"no plot: {err}"
    xs = [r[x_key] for r in rows]
    fig, ax = plt.subplots(figsize=(6, 4.2))
    ax.plot(xs, [r["raw_mjx_sps"] for r in rows], "o-", label="raw MJX physics")
    ax.plot(xs, [r["hzd_mjx_sps"] for r in rows], "s-", label="hzd_mjx ES generation")
    ax.set_xscale("log", base=2)
    if log_y:
        ax.set_yscale("log")
    else:
        # A linear axis from zero, so a flat curve looks flat.
        ax.set_ylim(0, 1.1 * max(max(r["raw_mjx_sps"], r["hzd_mjx_sps"]) for r in rows))
    ax.set_xticks(xs, [str(x) for x in xs])
    ax.set_xlabel(xlabel)
    ax.set_ylabel("samples (physics steps) / s")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return None


# ----------------------------------------------------------------------- reporting
def _fmt(x: float | None, digits: int = 3) -> str:
    if x is None:
        return "—"
    if abs(x) >= 1e6:
        return f"{x / 1e6:.{digits}f} M"
    if abs(x) >= 1e3:
        return f"{x / 1e3:.{digits}f} K"
    return f"{x:.{digits}g}"


def _ratio(a, b) -> str:
    return "—" if a is None or b is None or not b else f"{a / b:.3f}"


def main_table(payload: dict) -> str:
    raw, ours = payload["raw_mjx_sps"], payload["hzd_mjx_sps"]
    ours_sim = payload["hzd_mjx_sim_s_per_s"]
    p, t = payload["population"], payload["ticks"]
    rows = [
        ("raw MJX physics (mjx model, 2 ms)", f"batch {p}", raw, payload["raw_mjx_sim_s_per_s"]),
        ("hzd_mjx ES generation", f"pop {p}, {t} ticks", ours, ours_sim),
        (
            "Brax ES (brax.training.agents.es)",
            f"{p // 2} pairs, {t} ticks",
            payload["brax_es_sps"],
            payload["brax_es_sim_s_per_s"],
        ),
        (
            "C MuJoCo, full model (0.5 ms)",
            f"{payload['c_mujoco_cpu_cores'] or '—'} processes",
            payload["c_mujoco_cpu_sps"],
            payload["c_mujoco_cpu_sim_s_per_s"],
        ),
    ]
    lines = [
        "| measurement | setting | physics steps/s | sim s / wall s | steps/s ÷ raw MJX "
        "| hzd_mjx ÷ this (sim s/s) |",
        "|---|---|---:|---:|---:|---:|",
    ]
    for i, (name, setting, sps, sim) in enumerate(rows):
        same_model = i < 3  # the C row steps another model (other timestep)
        lines.append(
            f"| {name} | {setting} | {_fmt(sps)} | {_fmt(sim)} | "
            f"{_ratio(sps, raw) if same_model else '—'} | {_ratio(ours_sim, sim)} |"
        )
    return "\n".join(lines)


def sweep_table(rows, key: str, label: str) -> str:
    lines = [
        f"| {label} | raw MJX steps/s | hzd_mjx steps/s | ratio | peak GPU memory |",
        "|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        mem = r["peak_gpu_memory_bytes"]
        mem_s = "—" if mem is None else f"{mem / 2**30:.2f} GiB"
        if mem is not None and not r["peak_gpu_memory_is_this_measurement"]:
            mem_s = "≤ " + mem_s  # an earlier, larger run set the peak
        lines.append(
            f"| {r[key]} | {_fmt(r['raw_mjx_sps'])} | {_fmt(r['hzd_mjx_sps'])} | "
            f"{r['ratio_to_raw']:.3f} | {mem_s} |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--population", type=int, default=1024, help="rollouts per generation")
    parser.add_argument("--ticks", type=int, default=25, help="control ticks per episode")
    parser.add_argument("--skip-brax", action="store_true", help="leave out Brax's ES trainer")
    parser.add_argument("--skip-cpu", action="store_true", help="leave out C MuJoCo on CPU")
    parser.add_argument(
        "--brax-epochs", type=int, default=5, help="Brax ES epochs (>= 3: two compile)"
    )
    parser.add_argument(
        "--cpu-seconds", type=float, default=2.0, help="simulated seconds per CPU worker"
    )
    parser.add_argument(
        "--cpu-cores", type=int, default=0, help="CPU worker processes (0: os.cpu_count())"
    )
    parser.add_argument("--cpu-controller", choices=("pd", "none"), default="pd")
    parser.add_argument(
        "--populations", type=int, nargs="*", default=[], help="scaling sweep of (1), (2)"
    )
    parser.add_argument(
        "--horizons", type=int, nargs="*", default=[], help="ticks sweep at --population"
    )
    parser.add_argument(
        "--time-budget-s",
        type=float,
        default=0.0,
        help="> 0: start no further sweep point once this much wall time has passed",
    )
    args = parser.parse_args()
    if args.population < 2 or args.population % 2:
        parser.error("--population must be an even number >= 2 (antithetic pairs)")
    if any(p < 2 or p % 2 for p in args.populations):
        parser.error("--populations must be even numbers >= 2")
    if args.brax_epochs <= _BRAX_WARMUP_EPOCHS:
        parser.error(f"--brax-epochs must be > {_BRAX_WARMUP_EPOCHS} (those epochs compile)")

    import jax

    from benchmarks.common import RESULTS_DIR, RESULTS_MD, device_name, write_results
    from hzd_mjx.cassie.env import make_env
    from hzd_mjx.es import train as es_train

    env = make_env()
    p, t = args.population, args.ticks
    dev = device_name()
    print(f"device {dev}; population {p}, {t} ticks x {env.n_substeps} substeps", flush=True)

    # The main population first, then Brax and the CPU, then the sweeps (ascending), so
    # that --time-budget-s cuts sweep points, never the comparison itself. The peak-memory
    # stat only grows: each row says whether its measurement raised it.
    t_start = time.perf_counter()
    main_row = _ours_and_raw(env, p, t)
    print(
        f"(1) raw MJX      {_fmt(main_row['raw_mjx_sps'])} steps/s\n"
        f"(2) hzd_mjx ES   {_fmt(main_row['hzd_mjx_sps'])} steps/s "
        f"(ratio {main_row['ratio_to_raw']:.3f})",
        flush=True,
    )
    payload = {
        "population": p,
        "ticks": t,
        "substeps_per_tick": env.n_substeps,
        "raw_mjx_sps": main_row["raw_mjx_sps"],
        "raw_mjx_sim_s_per_s": main_row["raw_mjx_sim_s_per_s"],
        "hzd_mjx_sps": main_row["hzd_mjx_sps"],
        "hzd_mjx_sim_s_per_s": main_row["hzd_mjx_sim_s_per_s"],
        "hzd_mjx_ratio_to_raw": main_row["ratio_to_raw"],
        "hzd_mjx_peak_gpu_memory_bytes": main_row["peak_gpu_memory_bytes"],
        "hzd_mjx_policy_params": None,
        "raw_mjx": main_row["raw"],
        "hzd_mjx": main_row["ours"],
        "brax_es_sps": None,
        "brax_es_sim_s_per_s": None,
        "brax_es_ratio_to_hzd_mjx": None,
        "brax_es": {"skipped": True},
        "c_mujoco_cpu_sps": None,
        "c_mujoco_cpu_sim_s_per_s": None,
        "c_mujoco_cpu_cores": None,
        "c_mujoco_cpu": {"skipped": True},
    }
    spec, _ = es_train.make_policy_spec(env, jax.random.PRNGKey(0))
    payload["hzd_mjx_policy_params"] = spec.num_params

    if not args.skip_brax:
        try:
            brax = brax_es_sps(p, t, args.brax_epochs)
            payload["brax_es"] = brax
            payload["brax_es_sps"] = brax["physics_steps_per_s"]
            payload["brax_es_sim_s_per_s"] = brax["sim_seconds_per_wall_second"]
            payload["brax_es_ratio_to_hzd_mjx"] = (
                brax["physics_steps_per_s"] / payload["hzd_mjx_sps"]
            )
            print(
                f"(3) Brax ES      {_fmt(brax['physics_steps_per_s'])} steps/s "
                f"(hzd_mjx / Brax = {1 / payload['brax_es_ratio_to_hzd_mjx']:.2f})",
                flush=True,
            )
        except Exception as err:  # noqa: BLE001 - recorded, the other measurements go on
            payload["brax_es"] = {"error": f"{type(err).__name__}: {err}"}
            print(f"(3) Brax ES failed: {payload['brax_es']['error']}", flush=True)

    if not args.skip_cpu:
        cores = args.cpu_cores or os.cpu_count() or 1
        cpu = c_mujoco_cpu_sps(
            cores,
            args.cpu_seconds,
            episode_s=t * env.dt,
            min_height_m=float(env.config.termination.min_height_m),
            controller=args.cpu_controller,
        )
        payload["c_mujoco_cpu"] = cpu
        payload["c_mujoco_cpu_sps"] = cpu["physics_steps_per_s"]
        payload["c_mujoco_cpu_sim_s_per_s"] = cpu["sim_seconds_per_wall_second"]
        payload["c_mujoco_cpu_cores"] = cores
        print(
            f"(4) C MuJoCo     {_fmt(cpu['physics_steps_per_s'])} steps/s on {cores} cores "
            f"({cpu['sim_seconds_per_wall_second']:.1f} sim s/s)",
            flush=True,
        )

    skipped = []

    def out_of_time() -> bool:
        return 0 < args.time_budget_s <= time.perf_counter() - t_start

    by_pop = {p: main_row}
    for pop in sorted(set(args.populations) - {p}):
        if out_of_time():
            skipped.append(f"population {pop}")
            continue
        by_pop[pop] = _ours_and_raw(env, pop, t)
        print(f"  P {pop:6d}, {t} ticks: ratio {by_pop[pop]['ratio_to_raw']:.3f}", flush=True)
    pop_rows = [by_pop[pop] for pop in sorted(set(args.populations)) if pop in by_pop]
    horizon_rows = []
    for h in sorted(set(args.horizons)):
        if h != t and out_of_time():
            skipped.append(f"{h} ticks")
            continue
        row = main_row if h == t else _ours_and_raw(env, p, h)
        horizon_rows.append(row)
        if h != t:
            print(f"  P {p:6d}, {h} ticks: ratio {row['ratio_to_raw']:.3f}", flush=True)
    if skipped:
        print(f"time budget {args.time_budget_s:.0f} s spent; skipped {', '.join(skipped)}")
    payload["sweep_points_skipped_for_time"] = skipped

    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    tables = [main_table(payload)]
    sweeps = (
        ("scaling", pop_rows, "population", "population (= batch)", f"{t} ticks", True, "P"),
        (
            "horizons",
            horizon_rows,
            "ticks",
            "episode length (control ticks)",
            f"P {p}",
            False,
            "ticks",
        ),
    )
    for name, rows, key, xlabel, title, log_y, label in sweeps:
        if not rows:
            continue
        RESULTS_DIR.mkdir(exist_ok=True)
        png = RESULTS_DIR / f"{name}-{stamp}-{dev}.png"
        err = _plot(rows, key, xlabel, f"{title}, {dev}", png, log_y)
        fixed = {"ticks": t} if name == "scaling" else {"population": p}
        payload[name] = {**fixed, "rows": rows, "plot": None if err else png.name}
        if err:
            payload[name]["plot_error"] = err
        what = f"{t} ticks" if name == "scaling" else f"population {p}"
        tables.append(f"{name.capitalize()} sweep, {what}:\n\n" + sweep_table(rows, key, label))

    brax_part = (
        f"Brax ES {_fmt(payload['brax_es_sps'])} (hzd_mjx/Brax "
        f"{1 / payload['brax_es_ratio_to_hzd_mjx']:.2f})"
        if payload["brax_es_sps"]
        else "Brax ES " + ("skipped" if args.skip_brax else "failed")
    )
    cpu_part = (
        f"C MuJoCo full model on {payload['c_mujoco_cpu_cores']} cores "
        f"{_fmt(payload['c_mujoco_cpu_sps'])} ({payload['c_mujoco_cpu_sim_s_per_s']:.1f} sim s/s)"
        if payload["c_mujoco_cpu_sps"]
        else "C MuJoCo skipped"
    )
    line = (
        f"P{p} x {t} ticks: raw MJX {_fmt(payload['raw_mjx_sps'])} physics steps/s, hzd_mjx ES "
        f"{_fmt(payload['hzd_mjx_sps'])} ({payload['hzd_mjx_ratio_to_raw']:.2f} x raw), "
        f"{brax_part}, {cpu_part}"
    )
    path = write_results("compare", payload, line)
    text = "\n\n".join(tables)
    with RESULTS_MD.open("a") as f:
        f.write("\n" + text + "\n\n")
    print("\n" + text + f"\n\nwrote {path}", flush=True)


if __name__ == "__main__":
    main()

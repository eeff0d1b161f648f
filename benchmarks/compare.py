"""Our ES trainer against raw MJX, Brax's own ES trainer and the paper's CPU setting.

    python -m benchmarks.compare --population 1024 --ticks 25

All in one process on one machine, samples = physics steps:

1. raw MJX: `jit(vmap(scan(mjx.step)))` of the training model at batch = population, as
   many physics steps per call as one episode has (ticks × substeps), zero torque;
2. our ES generation (`hzd_mjx.es`) at the same population: ask, population rollouts of
   `--ticks` control ticks with the HZD controller every substep, tell
   (`benchmarks.sweeps`, which also runs the `--populations` / `--horizons` sweeps);
3. Brax's ES trainer (`brax.training.agents.es.train`) on the same `CassieWalk` env with
   a (32, 32, 32, 32) MLP and as many rollouts as ours (`benchmarks.brax_es`);
4. the paper's setting: C MuJoCo (`mujoco.mj_step`) on the full-fidelity 2 kHz model, one
   process per CPU core, each simulating `--cpu-seconds` of episodes of `--ticks` ticks
   under a numpy joint-PD hold of the home pose (`--cpu-controller none`: zero torque;
   `benchmarks.c_mujoco_cpu`).

Steps of models with different timesteps compare as simulated seconds per wall second.
Results go to benchmarks/results/compare-*.json and a table in benchmarks/RESULTS.md.
"""

import argparse
import os
from datetime import datetime

from benchmarks.brax_es import BRAX_WARMUP_EPOCHS, brax_es_sps
from benchmarks.c_mujoco_cpu import c_mujoco_cpu_sps
from benchmarks.common import fmt_rate
from benchmarks.sweeps import ours_and_raw, plot_sweep, run_sweeps, sweep_table, time_budget


def _ratio(a, b) -> str:
    return "—" if a is None or b is None or not b else f"{a / b:.3f}"


def main_table(payload: dict) -> str:
    """The four measurements side by side (markdown)."""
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
            f"| {name} | {setting} | {fmt_rate(sps)} | {fmt_rate(sim)} | "
            f"{_ratio(sps, raw) if same_model else '—'} | {_ratio(ours_sim, sim)} |"
        )
    return "\n".join(lines)


def _parse_args(argv=None) -> argparse.Namespace:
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
    args = parser.parse_args(argv)
    if args.population < 2 or args.population % 2:
        parser.error("--population must be an even number >= 2 (antithetic pairs)")
    if any(p < 2 or p % 2 for p in args.populations):
        parser.error("--populations must be even numbers >= 2")
    if args.brax_epochs <= BRAX_WARMUP_EPOCHS:
        parser.error(f"--brax-epochs must be > {BRAX_WARMUP_EPOCHS} (those epochs compile)")
    return args


def _main_payload(env, main_row: dict, num_params: int) -> dict:
    """The result JSON's measurements (1) and (2); (3) and (4) start as skipped."""
    return {
        "population": main_row["population"],
        "ticks": main_row["ticks"],
        "substeps_per_tick": env.n_substeps,
        "raw_mjx_sps": main_row["raw_mjx_sps"],
        "raw_mjx_sim_s_per_s": main_row["raw_mjx_sim_s_per_s"],
        "hzd_mjx_sps": main_row["hzd_mjx_sps"],
        "hzd_mjx_sim_s_per_s": main_row["hzd_mjx_sim_s_per_s"],
        "hzd_mjx_ratio_to_raw": main_row["ratio_to_raw"],
        "hzd_mjx_peak_gpu_memory_bytes": main_row["peak_gpu_memory_bytes"],
        "hzd_mjx_policy_params": num_params,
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


def _add_brax(payload: dict, args) -> None:
    try:
        brax = brax_es_sps(args.population, args.ticks, args.brax_epochs)
    except Exception as err:  # noqa: BLE001 - recorded, the other measurements go on
        payload["brax_es"] = {"error": f"{type(err).__name__}: {err}"}
        print(f"(3) Brax ES failed: {payload['brax_es']['error']}", flush=True)
        return
    payload["brax_es"] = brax
    payload["brax_es_sps"] = brax["physics_steps_per_s"]
    payload["brax_es_sim_s_per_s"] = brax["sim_seconds_per_wall_second"]
    payload["brax_es_ratio_to_hzd_mjx"] = brax["physics_steps_per_s"] / payload["hzd_mjx_sps"]
    print(
        f"(3) Brax ES      {fmt_rate(brax['physics_steps_per_s'])} steps/s "
        f"(hzd_mjx / Brax = {1 / payload['brax_es_ratio_to_hzd_mjx']:.2f})",
        flush=True,
    )


def _add_cpu(payload: dict, env, args) -> None:
    cores = args.cpu_cores or os.cpu_count() or 1
    cpu = c_mujoco_cpu_sps(
        cores,
        args.cpu_seconds,
        episode_s=args.ticks * env.dt,
        min_height_m=float(env.config.termination.min_height_m),
        controller=args.cpu_controller,
    )
    payload["c_mujoco_cpu"] = cpu
    payload["c_mujoco_cpu_sps"] = cpu["physics_steps_per_s"]
    payload["c_mujoco_cpu_sim_s_per_s"] = cpu["sim_seconds_per_wall_second"]
    payload["c_mujoco_cpu_cores"] = cores
    print(
        f"(4) C MuJoCo     {fmt_rate(cpu['physics_steps_per_s'])} steps/s on {cores} cores "
        f"({cpu['sim_seconds_per_wall_second']:.1f} sim s/s)",
        flush=True,
    )


def _add_sweeps(payload: dict, pop_rows: list, horizon_rows: list, dev: str) -> list[str]:
    """Plots and payload entries of the sweeps; returns their markdown tables."""
    from benchmarks.common import RESULTS_DIR

    p, t = payload["population"], payload["ticks"]
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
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
    tables = []
    for name, rows, key, xlabel, title, log_y, label in sweeps:
        if not rows:
            continue
        RESULTS_DIR.mkdir(exist_ok=True)
        png = RESULTS_DIR / f"{name}-{stamp}-{dev}.png"
        err = plot_sweep(rows, key, xlabel, f"{title}, {dev}", png, log_y)
        fixed = {"ticks": t} if name == "scaling" else {"population": p}
        payload[name] = {**fixed, "rows": rows, "plot": None if err else png.name}
        if err:
            payload[name]["plot_error"] = err
        what = f"{t} ticks" if name == "scaling" else f"population {p}"
        tables.append(f"{name.capitalize()} sweep, {what}:\n\n" + sweep_table(rows, key, label))
    return tables


def _summary_line(payload: dict, args) -> str:
    brax_part = (
        f"Brax ES {fmt_rate(payload['brax_es_sps'])} (hzd_mjx/Brax "
        f"{1 / payload['brax_es_ratio_to_hzd_mjx']:.2f})"
        if payload["brax_es_sps"]
        else "Brax ES " + ("skipped" if args.skip_brax else "failed")
    )
    cpu_part = (
        f"C MuJoCo full model on {payload['c_mujoco_cpu_cores']} cores "
        f"{fmt_rate(payload['c_mujoco_cpu_sps'])} "
        f"({payload['c_mujoco_cpu_sim_s_per_s']:.1f} sim s/s)"
        if payload["c_mujoco_cpu_sps"]
        else "C MuJoCo skipped"
    )
    return (
        f"P{payload['population']} x {payload['ticks']} ticks: raw MJX "
        f"{fmt_rate(payload['raw_mjx_sps'])} physics steps/s, hzd_mjx ES "
        f"{fmt_rate(payload['hzd_mjx_sps'])} ({payload['hzd_mjx_ratio_to_raw']:.2f} x raw), "
        f"{brax_part}, {cpu_part}"
    )


def main(argv=None) -> None:
    args = _parse_args(argv)
    import jax

    from benchmarks.common import RESULTS_MD, device_name, write_results
    from hzd_mjx import policy as pol
    from hzd_mjx.cassie.env import make_env

    env = make_env()
    p, t = args.population, args.ticks
    dev = device_name()
    print(f"device {dev}; population {p}, {t} ticks x {env.n_substeps} substeps", flush=True)

    # The main population first, then Brax and the CPU, then the sweeps (ascending), so
    # that --time-budget-s cuts sweep points, never the comparison itself. The peak-memory
    # stat only grows: each row says whether its measurement raised it.
    out_of_time = time_budget(args.time_budget_s)
    main_row = ours_and_raw(env, p, t)
    print(
        f"(1) raw MJX      {fmt_rate(main_row['raw_mjx_sps'])} steps/s\n"
        f"(2) hzd_mjx ES   {fmt_rate(main_row['hzd_mjx_sps'])} steps/s "
        f"(ratio {main_row['ratio_to_raw']:.3f})",
        flush=True,
    )
    spec, _ = pol.make_policy_spec(env, jax.random.PRNGKey(0))
    payload = _main_payload(env, main_row, spec.num_params)
    if not args.skip_brax:
        _add_brax(payload, args)
    if not args.skip_cpu:
        _add_cpu(payload, env, args)

    pop_rows, horizon_rows, skipped = run_sweeps(
        env, main_row, args.populations, args.horizons, out_of_time
    )
    if skipped:
        print(f"time budget {args.time_budget_s:.0f} s spent; skipped {', '.join(skipped)}")
    payload["sweep_points_skipped_for_time"] = skipped
    tables = [main_table(payload)] + _add_sweeps(payload, pop_rows, horizon_rows, dev)
    path = write_results("compare", payload, _summary_line(payload, args))
    text = "\n\n".join(tables)
    with RESULTS_MD.open("a") as f:
        f.write("\n" + text + "\n\n")
    print("\n" + text + f"\n\nwrote {path}", flush=True)


if __name__ == "__main__":
    main()

"""Our ES generation against raw MJX physics, as sweeps over population and episode length.

A point measures, in this process, raw `jit(vmap(scan(mjx.step)))` of the training model
at batch = population for as many physics steps as one episode has (ticks × substeps),
zero torque, and one jitted ES generation at the same population and ticks. Sweeps run in
ascending order and stop starting points once a time budget is spent; a sweep is drawn
(physics steps/s against the swept value) and tabled. Part of `benchmarks.compare`.
"""

import time

from benchmarks.common import fmt_rate


def ours_and_raw(env, population: int, ticks: int) -> dict:
    """One point: raw MJX and our ES generation at `population` rollouts of `ticks` ticks."""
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


def run_sweeps(env, main_row: dict, populations, horizons, out_of_time) -> tuple:
    """The population sweep at the main row's ticks and the horizon sweep at its population
    (the main row reused where a sweep holds its point). `out_of_time()` is asked before
    each new point. Returns (population rows, horizon rows, skipped point names)."""
    p, t = main_row["population"], main_row["ticks"]
    skipped = []
    by_pop = {p: main_row}
    for pop in sorted(set(populations) - {p}):
        if out_of_time():
            skipped.append(f"population {pop}")
            continue
        by_pop[pop] = ours_and_raw(env, pop, t)
        print(f"  P {pop:6d}, {t} ticks: ratio {by_pop[pop]['ratio_to_raw']:.3f}", flush=True)
    pop_rows = [by_pop[pop] for pop in sorted(set(populations)) if pop in by_pop]
    horizon_rows = []
    for h in sorted(set(horizons)):
        if h != t and out_of_time():
            skipped.append(f"{h} ticks")
            continue
        row = main_row if h == t else ours_and_raw(env, p, h)
        horizon_rows.append(row)
        if h != t:
            print(f"  P {p:6d}, {h} ticks: ratio {row['ratio_to_raw']:.3f}", flush=True)
    return pop_rows, horizon_rows, skipped


def time_budget(seconds: float):
    """`out_of_time()` for `run_sweeps`: True once `seconds` (> 0) have passed since now."""
    start = time.perf_counter()
    return lambda: 0 < seconds <= time.perf_counter() - start


def plot_sweep(rows, x_key: str, xlabel: str, title: str, path, log_y: bool) -> str | None:
    """Raw MJX and ES-generation steps/s against `x_key` (log 2 axis); a linear y axis
    starts at zero. Returns None, or why there is no plot."""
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


def sweep_table(rows, key: str, label: str) -> str:
    """A markdown table of sweep rows, one per value of `key` (column `label`)."""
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
            f"| {r[key]} | {fmt_rate(r['raw_mjx_sps'])} | {fmt_rate(r['hzd_mjx_sps'])} | "
            f"{r['ratio_to_raw']:.3f} | {mem_s} |"
        )
    return "\n".join(lines)

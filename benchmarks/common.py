"""Shared helpers for the benchmark scripts: environment facts, JSON and RESULTS.md output."""

import json
import platform
import time
from datetime import date, datetime
from pathlib import Path

import jax

HERE = Path(__file__).resolve().parent
RESULTS_DIR = HERE / "results"
RESULTS_MD = HERE / "RESULTS.md"


def device_name() -> str:
    dev = jax.devices()[0]
    if dev.platform == "cpu":
        kind = f"{_cpu_model()}x{__import__('os').cpu_count()}"
    else:
        kind = getattr(dev, "device_kind", "") or "unknown"
    return f"{dev.platform}-{kind}".replace(" ", "_")


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip().split(" ")[0] + "_" + line.split()[-1]
    except OSError:
        pass
    return platform.machine()


def versions() -> dict:
    import mujoco

    out = {
        "jax": jax.__version__,
        "mujoco": mujoco.__version__,
        "python": platform.python_version(),
    }
    try:
        import brax

        out["brax"] = brax.__version__
    except Exception:  # noqa: BLE001 - brax is optional for the raw-physics numbers
        pass
    return out


def peak_memory_bytes() -> int | None:
    try:
        stats = jax.devices()[0].memory_stats()
    except Exception:  # noqa: BLE001 - CPU devices have no memory stats
        return None
    return int(stats.get("peak_bytes_in_use", 0)) if stats else None


def timed(fn, *args, repeats: int = 3):
    """(compile+first-run seconds, median seconds of `repeats` further runs, last output)."""
    t0 = time.perf_counter()
    out = jax.block_until_ready(fn(*args))
    first = time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - t0)
    times.sort()
    return first, times[len(times) // 2], out


def write_results(name: str, payload: dict, summary_line: str) -> Path:
    RESULTS_DIR.mkdir(exist_ok=True)
    payload = {"date": date.today().isoformat(), "device": device_name(), **versions(), **payload}
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    path = RESULTS_DIR / f"{name}-{stamp}-{device_name()}.json"
    path.write_text(json.dumps(payload, indent=2))
    with RESULTS_MD.open("a") as f:
        v = versions()
        f.write(
            f"- {date.today().isoformat()} `{name}` on {device_name()} (jax {v['jax']}, mujoco/mjx "
            f"{v['mujoco']}): {summary_line} [{path.name}]\n"
        )
    return path


def set_solver_iterations(env, iterations: int, ls_iterations: int) -> None:
    """Give `env` (a `CassieWalk`) these Newton / line-search iterations, in its MuJoCo
    model and in the MJX model built from it (`env.sys`)."""
    from mujoco import mjx

    env.mj_model.opt.iterations, env.mj_model.opt.ls_iterations = iterations, ls_iterations
    env.sys = mjx.put_model(env.mj_model)


def fmt_rate(x: float | None, digits: int = 3) -> str:
    """A rate for a table: 1.234 M, 56.7 K, 89 or — (None)."""
    if x is None:
        return "—"
    if abs(x) >= 1e6:
        return f"{x / 1e6:.{digits}f} M"
    if abs(x) >= 1e3:
        return f"{x / 1e3:.{digits}f} K"
    return f"{x:.{digits}g}"

"""Raw MJX physics throughput of the training model, and C MuJoCo on one CPU core.

    python -m benchmarks.physics_sps --batch-sizes 1024 4096 16384

Each batch runs `jit(vmap(scan(mjx.step)))` for `--steps` physics steps from the home
pose (small random joint offsets, zero torque). Reports physics steps/s and simulated
seconds per wall second (steps/s × timestep), so models with other timesteps compare.
"""

import argparse
import time

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from benchmarks.common import peak_memory_bytes, timed, write_results
from hzd_mjx.cassie.model import home_qpos, load_mj_model


def make_raw_rollout(mj_model: mujoco.MjModel, steps: int):
    model = mjx.put_model(mj_model)
    home = jnp.asarray(home_qpos(mj_model), jnp.float32)

    def one(key):
        data = mjx.make_data(model)
        noise = 0.01 * jax.random.normal(key, (mj_model.nq,)).at[:7].set(0.0)
        data = mjx.forward(model, data.replace(qpos=home + noise))

        def body(d, _):
            return mjx.step(model, d), None

        data, _ = jax.lax.scan(body, data, None, steps)
        return data.qpos[2]

    return jax.jit(jax.vmap(one))


def raw_mjx_sps(mj_model, batch: int, steps: int) -> dict:
    fn = make_raw_rollout(mj_model, steps)
    keys = jax.random.split(jax.random.PRNGKey(0), batch)
    compile_s, run_s, out = timed(fn, keys)
    assert np.all(np.isfinite(np.asarray(out)))
    sps = batch * steps / run_s
    return {
        "batch": batch,
        "steps_per_call": steps,
        "compile_s": compile_s,
        "call_s": run_s,
        "physics_steps_per_s": sps,
        "sim_seconds_per_wall_second": sps * mj_model.opt.timestep,
        "peak_gpu_memory_bytes": peak_memory_bytes(),
    }


def c_mujoco_steps_per_second(model: mujoco.MjModel, seconds: float = 2.0) -> float:
    """mj_step calls per wall second of one robot from `home` on this CPU core."""
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    n = int(round(seconds / model.opt.timestep))
    t0 = time.perf_counter()
    for _ in range(n):
        mujoco.mj_step(model, data)
    return n / (time.perf_counter() - t0)


def c_mujoco_sps(variant: str, seconds: float = 2.0) -> dict:
    model = load_mj_model(variant)
    sps = c_mujoco_steps_per_second(model, seconds)
    return {
        "model": variant,
        "timestep_s": model.opt.timestep,
        "steps_per_s_one_core": sps,
        "sim_seconds_per_wall_second": sps * model.opt.timestep,
    }


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--batch-sizes", type=int, nargs="+", default=[1024, 4096, 16384])
    parser.add_argument("--steps", type=int, default=100, help="physics steps per timed call")
    args = parser.parse_args()
    mj_model = load_mj_model("mjx")
    rows = []
    for b in args.batch_sizes:
        row = raw_mjx_sps(mj_model, b, args.steps)
        rows.append(row)
        print(
            f"batch {b:6d}: {row['physics_steps_per_s'] / 1e6:7.3f} M steps/s, "
            f"{row['sim_seconds_per_wall_second']:9.0f} sim s/s (compile {row['compile_s']:.0f} s)",
            flush=True,
        )
    cpu = [c_mujoco_sps("mjx"), c_mujoco_sps("full")]
    for r in cpu:
        print(f"C MuJoCo {r['model']}: {r['steps_per_s_one_core']:.0f} steps/s on one core")
    best = max(rows, key=lambda r: r["physics_steps_per_s"])
    line = (
        f"raw MJX {best['physics_steps_per_s'] / 1e6:.2f} M steps/s at batch {best['batch']} "
        f"({best['sim_seconds_per_wall_second']:.0f} sim s/s); C MuJoCo one core: "
        f"{cpu[0]['steps_per_s_one_core']:.0f} (mjx model), "
        f"{cpu[1]['steps_per_s_one_core']:.0f} (full)"
    )
    write_results("physics_sps", {"mjx": rows, "c_mujoco": cpu}, line)


if __name__ == "__main__":
    main()

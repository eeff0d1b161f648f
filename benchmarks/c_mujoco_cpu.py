"""The paper's setting: C MuJoCo (`mujoco.mj_step`) on the full-fidelity 2 kHz model, one
process per CPU core.

Each process simulates `sim_seconds` of episodes from the home keyframe (reset at episode
end or on a fall) under a numpy joint-PD hold of the home pose (`controller="none"`: zero
torque). Standing is unstable, so an episode ends on a fall. Part of `benchmarks.compare`.
"""

import os
import statistics
import time

import numpy as np

# Joint-PD gains of the CPU hold (joint side, N·m/rad and N·m·s/rad), per leg motor order
# hip roll, hip yaw, hip pitch, knee, foot.
_PD_KP = np.array([800.0, 400.0, 600.0, 800.0, 100.0] * 2)
_PD_KD = 0.05 * _PD_KP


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

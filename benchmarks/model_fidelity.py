"""Choose the MJX training model's timestep by measurement (C MuJoCo, CPU).

    python -m benchmarks.model_fidelity [--timesteps 0.0005 0.001 0.002 0.003 0.004]

For each timestep of the feet-only training model this reports:
- loop error: the largest `connect` equality violation (m) during (a) a 1 s joint PD
  hold of the home pose with the pelvis welded, legs hanging, and (b) 0.5 s standing
  on the floor with the pelvis free under the same PD hold;
- energy drift: relative change of total energy over 2 s of a fixed-base, unactuated,
  undamped swing of the legs from a perturbed home pose;
- agreement with the full-fidelity model (all collisions, 0.5 ms, PGS) on one open-loop
  torque sequence (fixed base, sinusoids): RMS and max actuated-joint difference (rad);
- steps/s of one C MuJoCo model on one core.
Writes benchmarks/results/model_fidelity.json and prints a Markdown table.
"""

import argparse
import json
import platform
from datetime import date
from pathlib import Path

import mujoco
import numpy as np

from benchmarks.physics_sps import c_mujoco_steps_per_second
from hzd_mjx.cassie import constants as c
from hzd_mjx.cassie.model import load_mj_model

RESULTS = Path(__file__).resolve().parent / "results"
KP = np.array([200.0, 200, 200, 200, 50] * 2)
KD = np.array([10.0, 10, 10, 10, 2] * 2)


def _motor_addresses(model):
    qadr = np.array([model.jnt_qposadr[model.joint(n).id] for n in c.MOTOR_JOINTS])
    vadr = np.array([model.jnt_dofadr[model.joint(n).id] for n in c.MOTOR_JOINTS])
    return qadr, vadr


def loop_error(data) -> float:
    eq = data.efc_pos[: data.nefc][
        data.efc_type[: data.nefc] == mujoco.mjtConstraint.mjCNSTR_EQUALITY
    ]
    return float(np.abs(eq).max()) if eq.size else 0.0


def pd_hold(model, seconds: float) -> dict:
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    qadr, vadr = _motor_addresses(model)
    target = data.qpos[qadr].copy()
    gear = model.actuator_gear[:, 0]
    worst_loop, worst_joint = 0.0, 0.0
    for _ in range(int(round(seconds / model.opt.timestep))):
        tau = KP * (target - data.qpos[qadr]) - KD * data.qvel[vadr]
        data.ctrl[:] = np.clip(tau / gear, *model.actuator_ctrlrange.T)
        mujoco.mj_step(model, data)
        worst_loop = max(worst_loop, loop_error(data))
        worst_joint = max(worst_joint, float(np.abs(data.qpos[qadr] - target).max()))
    finite = bool(np.all(np.isfinite(data.qpos)))
    return {"loop_error_max_m": worst_loop, "joint_error_max_rad": worst_joint, "finite": finite}


def energy_drift(model, seconds: float = 2.0) -> float:
    model = _copy_undamped(model)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    qadr, _ = _motor_addresses(model)
    data.qpos[qadr[[2, 7]]] += 0.3  # swing both hips forward and let go
    mujoco.mj_forward(model, data)
    e0 = data.energy.sum()
    scale = abs(data.energy[0]) + abs(data.energy[1]) + 1e-9
    for _ in range(int(round(seconds / model.opt.timestep))):
        mujoco.mj_step(model, data)
    if not np.all(np.isfinite(data.qpos)):
        return float("inf")
    return float(abs(data.energy.sum() - e0) / scale)


def _copy_undamped(model):
    model = copy_model(model)
    model.dof_damping[:] = 0.0
    model.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
    return model


def copy_model(model):
    import copy

    return copy.deepcopy(model)


def torque_sequence(seconds: float, dt: float) -> np.ndarray:
    """Open-loop joint torques [T, 10] (N·m): sinusoids at 1–3 Hz, 30 % of the limits."""
    t = np.arange(int(round(seconds / dt)))[:, None] * dt
    freq = np.linspace(1.0, 3.0, c.NU)[None]
    return 0.3 * c.JOINT_TORQUE_LIMIT_NM[None] * np.sin(2 * np.pi * freq * t)


def replay(model, seconds: float) -> np.ndarray:
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    qadr, _ = _motor_addresses(model)
    taus = torque_sequence(seconds, model.opt.timestep)
    gear = model.actuator_gear[:, 0]
    out = []
    for tau in taus:
        data.ctrl[:] = np.clip(tau / gear, *model.actuator_ctrlrange.T)
        mujoco.mj_step(model, data)
        out.append(data.qpos[qadr].copy())
    return np.array(out)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--timesteps", type=float, nargs="+", default=[0.0005, 0.001, 0.002, 0.003, 0.004]
    )
    args = parser.parse_args()

    full_fixed = load_mj_model("full", fixed_base=True)
    seconds = 1.0
    reference = replay(full_fixed, seconds)
    rows = []
    for dt in args.timesteps:
        fixed = load_mj_model("mjx", fixed_base=True, timestep=dt)
        free = load_mj_model("mjx", timestep=dt)
        traj = replay(fixed, seconds)
        stride = int(round(dt / full_fixed.opt.timestep))
        ref = reference[stride - 1 :: stride][: len(traj)]
        diff = traj[: len(ref)] - ref
        row = {
            "timestep_s": dt,
            "hanging_pd_hold": pd_hold(fixed, 1.0),
            "standing_pd_hold_0p5s": pd_hold(free, 0.5),
            "energy_drift_rel_2s": energy_drift(fixed),
            "full_model_agreement_rms_rad": float(np.sqrt(np.mean(diff**2)))
            if np.all(np.isfinite(diff))
            else float("inf"),
            "full_model_agreement_max_rad": float(np.abs(diff).max())
            if np.all(np.isfinite(diff))
            else float("inf"),
            "c_mujoco_steps_per_s": c_mujoco_steps_per_second(free, 1.0),
        }
        row["sim_seconds_per_wall_second"] = row["c_mujoco_steps_per_s"] * dt
        rows.append(row)
    full_free = load_mj_model("full")
    result = {
        "date": date.today().isoformat(),
        "machine": platform.processor() or platform.machine(),
        "mujoco": mujoco.__version__,
        "full_model": {
            "timestep_s": full_free.opt.timestep,
            "standing_pd_hold_0p5s": pd_hold(full_free, 0.5),
            "c_mujoco_steps_per_s": c_mujoco_steps_per_second(full_free, 1.0),
        },
        "mjx_model": rows,
    }
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "model_fidelity.json").write_text(json.dumps(result, indent=2))
    header = ["dt (ms)", "loop err hanging (mm)", "loop err standing (mm)", "energy drift 2 s"]
    header += ["vs full RMS / max (rad)", "C steps/s", "sim s / wall s"]
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for r in rows:
        cells = [
            f"{r['timestep_s'] * 1e3:g}",
            f"{r['hanging_pd_hold']['loop_error_max_m'] * 1e3:.2f}",
            f"{r['standing_pd_hold_0p5s']['loop_error_max_m'] * 1e3:.2f}",
            f"{r['energy_drift_rel_2s']:.3g}",
            f"{r['full_model_agreement_rms_rad']:.4f} / {r['full_model_agreement_max_rad']:.4f}",
            f"{r['c_mujoco_steps_per_s']:.0f}",
            f"{r['sim_seconds_per_wall_second']:.1f}",
        ]
        print("| " + " | ".join(cells) + " |")
    full = result["full_model"]
    loop_mm = full["standing_pd_hold_0p5s"]["loop_error_max_m"] * 1e3
    print(
        f"full model: {full['c_mujoco_steps_per_s']:.0f} steps/s, "
        f"standing loop err {loop_mm:.2f} mm"
    )


if __name__ == "__main__":
    main()

"""Build the two shipped Cassie models from `cassie_reference.xml` (osudrl/cassie-mujoco-sim).

    python assets/cassie/build_models.py [--mjx-timestep 0.002]

Writes `cassie_full.xml` (full fidelity) and `cassie_mjx.xml` (MJX training model),
both with a `home` keyframe found by settling the robot in C MuJoCo. Run it only when
the source or the recipe changes; the outputs are committed. See README.md beside it.
"""

import argparse
from pathlib import Path

import mujoco
import numpy as np

HERE = Path(__file__).resolve().parent
SOURCE_XML = HERE / "cassie_reference.xml"

MOTOR_JOINTS = [
    f"{leg}-{j}"
    for leg in ("left", "right")
    for j in ("hip-roll", "hip-yaw", "hip-pitch", "knee", "foot")
]
#: Standing joint targets (rad) of the actuated joints, per leg: hip roll, yaw, pitch,
#: knee, foot. Hip pitch / knee / foot as in osudrl apex's neutral pose.
STAND_TARGET = np.array(
    [0.0045, 0.0, 0.4973, -1.1997, -1.5968, -0.0045, 0.0, 0.4973, -1.1997, -1.5968]
)


def _name_foot_geoms(spec: mujoco.MjSpec) -> None:
    for leg in ("left", "right"):
        foot = spec.body(f"{leg}-foot")
        capsules = [g for g in foot.geoms if g.type == mujoco.mjtGeom.mjGEOM_CAPSULE]
        assert len(capsules) == 1, capsules
        capsules[0].name = f"{leg}-foot-collision"


def _common_edits(spec: mujoco.MjSpec) -> None:
    spec.meshdir = "meshes"
    for g in list(spec.geoms):
        if g.name.startswith("box"):  # the stairs at y = 20 m
            spec.delete(g)
    _name_foot_geoms(spec)


def full_spec() -> mujoco.MjSpec:
    """Full fidelity: every link collision, 2 kHz, the source's PGS solver."""
    spec = mujoco.MjSpec.from_file(str(SOURCE_XML))
    _common_edits(spec)
    spec.modelname = "cassie_full"
    return spec


def mjx_spec(timestep: float, iterations: int, ls_iterations: int) -> mujoco.MjSpec:
    """MJX training model: feet-only contacts, Newton solver, no meshes or sensors."""
    spec = mujoco.MjSpec.from_file(str(SOURCE_XML))
    _common_edits(spec)
    spec.modelname = "cassie_mjx"
    for g in list(spec.geoms):
        if g.type == mujoco.mjtGeom.mjGEOM_MESH:
            spec.delete(g)
        elif g.name == "floor":
            g.condim = 3
            g.friction = [1.0, 0.005, 0.0001]
        elif g.name.endswith("foot-collision"):
            g.contype, g.conaffinity = 1, 0
            g.condim = 3
            g.friction = [1.0, 0.005, 0.0001]
            g.rgba = [0.1, 0.5, 0.9, 1.0]
        else:  # every other link collision goes
            spec.delete(g)
    for floor in [g for g in spec.geoms if g.name == "floor"]:
        floor.contype, floor.conaffinity = 0, 1
    for m in list(spec.meshes):
        spec.delete(m)
    for s in list(spec.sensors):
        spec.delete(s)
    for s in list(spec.sites):
        if s.name.startswith("range"):
            spec.delete(s)
    spec.option.timestep = timestep
    spec.option.solver = mujoco.mjtSolver.mjSOL_NEWTON
    spec.option.iterations = iterations
    spec.option.ls_iterations = ls_iterations
    # Visual-only skybox/lights stay: they cost MJX nothing.
    return spec


def settle_home(model: mujoco.MjModel, target: np.ndarray, seconds: float = 3.0) -> np.ndarray:
    """Settle the robot standing: actuated joints PD-held at STAND_TARGET, the pelvis
    kept upright over the origin (x, y and orientation projected back every step,
    height free), so the loops close and the springs load under the robot's weight."""
    data = mujoco.MjData(model)
    data.qpos[:] = model.qpos0
    qadr = np.array([model.jnt_qposadr[model.joint(n).id] for n in MOTOR_JOINTS])
    vadr = np.array([model.jnt_dofadr[model.joint(n).id] for n in MOTOR_JOINTS])
    # Passive joints from osudrl apex's neutral pose (left leg; the right mirrors the
    # achilles quaternion's x and z), so the foot crank starts inside its range.
    for leg, sign in (("left", 1.0), ("right", -1.0)):
        data.qpos[model.jnt_qposadr[model.joint(f"{leg}-achilles-rod").id] + np.arange(4)] = [
            0.9785,
            sign * -0.0164,
            0.01787,
            sign * -0.2049,
        ]
        for name, value in (("tarsus", 1.4267), ("foot-crank", -1.5244), ("plantar-rod", 1.5244)):
            data.qpos[model.jnt_qposadr[model.joint(f"{leg}-{name}").id]] = value
    data.qpos[qadr] = target
    data.qpos[2] = 1.01
    gear = model.actuator_gear[:, 0]
    kp = np.array([400.0, 400, 400, 400, 100] * 2)
    kd = np.array([20.0, 20, 20, 20, 5] * 2)
    for _ in range(int(seconds / model.opt.timestep)):
        tau = kp * (target - data.qpos[qadr]) - kd * data.qvel[vadr]
        data.ctrl[:] = np.clip(
            tau / gear, model.actuator_ctrlrange[:, 0], model.actuator_ctrlrange[:, 1]
        )
        mujoco.mj_step(model, data)
        data.qpos[0:2] = 0.0
        data.qpos[3:7] = [1.0, 0.0, 0.0, 0.0]
        data.qvel[0:2] = 0.0
        data.qvel[3:6] = 0.0
    mujoco.mj_forward(model, data)
    return data.qpos.copy()


def add_home(spec: mujoco.MjSpec, qpos: np.ndarray) -> None:
    for k in list(spec.keys):
        spec.delete(k)
    spec.add_key(name="home", qpos=qpos.tolist())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--mjx-timestep", type=float, default=0.002)
    parser.add_argument("--iterations", type=int, default=4)
    parser.add_argument("--ls-iterations", type=int, default=8)
    args = parser.parse_args()

    full = full_spec()
    full_model = full.compile()
    target = STAND_TARGET.copy()
    foot_idx = [4, 9]
    for _ in range(4):  # level the feet: toe and heel sites at the same height
        home = settle_home(full_model, target)
        data = mujoco.MjData(full_model)
        data.qpos[:] = home
        mujoco.mj_kinematics(full_model, data)
        for leg, i in zip(("left", "right"), foot_idx, strict=True):
            dz = data.site(f"{leg}-toe").xpos[2] - data.site(f"{leg}-heel").xpos[2]
            length = np.linalg.norm(data.site(f"{leg}-toe").xpos - data.site(f"{leg}-heel").xpos)
            target[i] += np.arcsin(dz / length)
    print("stand target:", np.round(target, 4).tolist(), "toe-heel dz:", dz)
    add_home(full, home)
    (HERE / "cassie_full.xml").write_text(full.to_xml())

    mjx = mjx_spec(args.mjx_timestep, args.iterations, args.ls_iterations)
    add_home(mjx, home)
    (HERE / "cassie_mjx.xml").write_text(mjx.to_xml())
    print("home qpos:", np.round(home, 4).tolist())


if __name__ == "__main__":
    main()

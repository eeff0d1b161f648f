"""Load and check the Cassie MJCF from `assets/cassie/` as a MuJoCo model (`mjx.put_model`
makes the MJX model from it)."""

from pathlib import Path

import mujoco
import numpy as np

from hzd_mjx.cassie import constants as c

VARIANTS = {"mjx": c.MJX_MODEL_XML, "full": c.FULL_MODEL_XML}


class ModelFileError(ValueError):
    """The model file is missing or is not the Cassie model this package expects."""


def _spec_from_file(path: Path) -> mujoco.MjSpec:
    path = Path(path)
    if not path.is_file():
        raise ModelFileError(f"Cassie model file not found: {path}")
    try:
        return mujoco.MjSpec.from_file(str(path))
    except Exception as err:  # mujoco raises ValueError with the parser's message
        raise ModelFileError(f"could not parse Cassie model file {path}: {err}") from err


def load_mj_model(
    variant: str = "mjx",
    *,
    fixed_base: bool = False,
    timestep: float | None = None,
    path: str | Path | None = None,
) -> mujoco.MjModel:
    """Compile a Cassie MuJoCo model.

    Args:
      variant: "mjx" (feet-only training model) or "full" (all link collisions, 2 kHz).
      fixed_base: weld the pelvis to the world (removes its 3 slide + 1 ball joints, so
        nq = 28, nv = 26); for tests that hold the pelvis.
      timestep: override the file's timestep (s).
      path: load this MJCF instead of the shipped file of `variant`.
    """
    if path is None:
        if variant not in VARIANTS:
            raise ValueError(f"unknown model variant {variant!r}; choose one of {sorted(VARIANTS)}")
        path = VARIANTS[variant]
    spec = _spec_from_file(Path(path))
    if fixed_base:
        pelvis = spec.body(c.PELVIS_BODY)
        for joint in list(pelvis.joints):
            spec.delete(joint)
        for key in list(spec.keys):  # keyframes hold the free-base qpos layout
            home = np.asarray(key.qpos)
            key.qpos = home[7:].tolist()
        pelvis.pos = [0.0, 0.0, 1.2]
    if timestep is not None:
        if not timestep > 0:
            raise ValueError(f"timestep must be positive, got {timestep}")
        spec.option.timestep = timestep
    try:
        model = spec.compile()
    except Exception as err:
        raise ModelFileError(f"could not compile Cassie model {path}: {err}") from err
    _check_model(model, path, fixed_base)
    return model


def _check_model(model: mujoco.MjModel, path, fixed_base: bool) -> None:
    nq, nv = (c.NQ - 7, c.NV - 6) if fixed_base else (c.NQ, c.NV)
    problems = []
    if (model.nq, model.nv, model.nu) != (nq, nv, c.NU):
        problems.append(f"nq/nv/nu = {model.nq}/{model.nv}/{model.nu}, expected {nq}/{nv}/{c.NU}")
    for name in c.MOTOR_JOINTS:
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name) < 0:
            problems.append(f"joint {name!r} missing")
    if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, c.HOME_KEYFRAME) < 0:
        problems.append(f"keyframe {c.HOME_KEYFRAME!r} missing")
    if problems:
        raise ModelFileError(f"{path} is not the expected Cassie model: " + "; ".join(problems))


def home_qpos(model: mujoco.MjModel) -> np.ndarray:
    """qpos [nq] of the `home` standing keyframe (feet on the floor, loops closed)."""
    return model.key(c.HOME_KEYFRAME).qpos.copy()

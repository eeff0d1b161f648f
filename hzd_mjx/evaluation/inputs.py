"""What an evaluation reads, checked before it writes anything.

A run directory gives the env config (``config.json`` over today's defaults, through the
trainer's own loader, so an old run's keys are migrated the same way) and the parameters
(``params.npz`` or another portable file); the files behind the parameters give the
training time (`lineage.params_provenance`). Every problem found here raises a ValueError
(:class:`EvaluationInputError`, or the parameter loader's `CheckpointError`) whose message
names the file and what is wrong with it.

A run of `hzd_mjx.ppo.train` (its config.json names a ``method``) gives a
`ppo.methods.PPOPolicy` on its method's env instead; the engines take either (``env``,
``params``, ``controller(dt_s)``).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from hzd_mjx.cassie.env import CassieWalk, default_config
from hzd_mjx.evaluation.engines import EvalPolicy
from hzd_mjx.runs.checkpoint import load_params_portable
from hzd_mjx.runs.config import load_run_config
from hzd_mjx.runs.lineage import params_provenance


class EvaluationInputError(ValueError):
    """A run directory, config or parameter file that cannot be evaluated."""


@dataclasses.dataclass(frozen=True)
class EvalInputs:
    """policy: env + parameters; params_path: the file they came from (None: nominal);
    params_meta: its metadata; provenance: `params_provenance` of it (None: nominal)."""

    policy: EvalPolicy
    params_path: Path | None
    params_meta: dict
    provenance: dict | None


def run_env(run_dir: Path) -> CassieWalk:
    """The env of the run in `run_dir`, as configured in its ``config.json``."""
    path = Path(run_dir) / "config.json"
    try:
        cfg = load_run_config(run_dir).env  # its errors name the file and the keys
    except (OSError, ValueError) as err:
        raise EvaluationInputError(str(err)) from err
    try:
        return CassieWalk(cfg)
    except (TypeError, ValueError) as err:
        raise EvaluationInputError(f"{path}: invalid env config: {err}") from err


def provenance(params_path: Path) -> dict:
    """`lineage.params_provenance` of the file, its errors as EvaluationInputError."""
    try:
        return params_provenance(params_path)
    except (OSError, ValueError) as err:
        raise EvaluationInputError(
            f"cannot trace the training behind {params_path}: {err}"
        ) from err


def _ppo_method(run_dir: Path) -> str | None:
    """The ``method`` a PPO run's config.json names (None for an ES run or no config)."""
    path = run_dir / "config.json"
    try:
        saved = json.loads(path.read_text()) if path.is_file() else {}
    except (OSError, json.JSONDecodeError) as err:
        raise EvaluationInputError(f"{path}: not valid JSON: {err}") from err
    return saved.get("method") if isinstance(saved, dict) else None


def _ppo_inputs(run_dir: Path, params_path: Path) -> EvalInputs:
    """The inputs of a run of `hzd_mjx.ppo.train`: its method's env and PPO policy."""
    # Imported here so that evaluating an ES run never loads Brax's PPO (nor the joystick
    # task); hzd_mjx.ppo does not import the evaluation, so this hides no cycle.
    from hzd_mjx.ppo import train as ppo_train

    try:
        cfg = ppo_train.load_config(run_dir)
        template = ppo_train.make_policy(cfg)
    except (TypeError, ValueError) as err:
        raise EvaluationInputError(str(err)) from err
    params, meta = load_params_portable(params_path, expected_dim=int(template.params.shape[0]))
    policy = ppo_train.make_policy(cfg, params)
    return EvalInputs(policy, params_path, meta, provenance(params_path))


def load_inputs(run_dir: Path | None, params_path: Path | None = None) -> EvalInputs:
    """Everything `evaluate` needs, checked. `run_dir` None: the nominal gait (default
    config, all-zero network); `params_path` None: ``run_dir/params.npz``."""
    if run_dir is None:
        return EvalInputs(EvalPolicy(CassieWalk(default_config())), None, {}, None)
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise EvaluationInputError(f"run directory {run_dir} does not exist")
    params_path = Path(params_path) if params_path is not None else run_dir / "params.npz"
    if _ppo_method(run_dir) is not None:
        return _ppo_inputs(run_dir, params_path)
    env = run_env(run_dir) if (run_dir / "config.json").is_file() else CassieWalk()
    num_params = int(EvalPolicy(env).params.shape[0])
    # A missing, corrupt, misshapen or non-finite file is refused here, naming the file.
    params, meta = load_params_portable(params_path, expected_dim=num_params)
    policy = EvalPolicy(env, params)
    return EvalInputs(policy, params_path, meta, provenance(params_path))

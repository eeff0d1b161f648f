"""Evaluation of a trained policy: the paper's three results in MJX and in C MuJoCo.

* `engines`: the two simulators (batched MJX on the training model, C MuJoCo on the
  full-fidelity model), both stepping `hzd_mjx.walking_controller`;
* `metrics`: tracking errors, limit cycle, largest push survived, acceptance;
* `protocol`: `Protocol` (durations, commands, forces), `QUICK`, `evaluate_engine`;
* `robustness`: command steps, observation latency and pushes of every direction and
  duration (`RobustnessProtocol`, `QUICK_ROBUSTNESS`, `evaluate_robustness`);
* `inputs`: the run directory, config and parameters, checked before anything is written;
* `plots`: the evaluation's figures;
* `walk_check`: a short walking check in MJX, one batch (the first training command ends
  with it).

The command line is `python -m hzd_mjx.evaluate` (`hzd_mjx/evaluate.py`).
"""

from hzd_mjx.evaluation.engines import (
    ENGINES,
    CMujocoEngine,
    EvalPolicy,
    MJXEngine,
    make_engine,
    render_video,
)
from hzd_mjx.evaluation.inputs import EvalInputs, EvaluationInputError, load_inputs
from hzd_mjx.evaluation.metrics import (
    acceptance,
    largest_survived,
    limit_cycle_metrics,
    step_averages,
    tracking_acceptance,
    tracking_errors,
    tracking_summary,
)
from hzd_mjx.evaluation.protocol import QUICK, Protocol, evaluate_engine, run_tracking
from hzd_mjx.evaluation.robustness import (
    QUICK_ROBUSTNESS,
    RobustnessProtocol,
    evaluate_robustness,
)

__all__ = [
    "ENGINES",
    "QUICK",
    "QUICK_ROBUSTNESS",
    "CMujocoEngine",
    "EvalInputs",
    "EvalPolicy",
    "EvaluationInputError",
    "MJXEngine",
    "Protocol",
    "RobustnessProtocol",
    "acceptance",
    "evaluate_engine",
    "evaluate_robustness",
    "largest_survived",
    "limit_cycle_metrics",
    "load_inputs",
    "make_engine",
    "render_video",
    "run_tracking",
    "step_averages",
    "tracking_acceptance",
    "tracking_errors",
    "tracking_summary",
]

"""Moved to `hzd_mjx.runs.checkpoint`; this name stays until its last importers move."""

from hzd_mjx.runs.checkpoint import (  # noqa: F401
    CheckpointError,
    CheckpointManager,
    load_params_portable,
    save_params_portable,
)
from hzd_mjx.runs.fingerprint import config_diff, config_fingerprint  # noqa: F401

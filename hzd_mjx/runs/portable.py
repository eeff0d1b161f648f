"""Portable parameter files: a flat parameter vector and JSON metadata in a plain ``.npz``.

Written by every run (``params.npz``, ``params_first_tracking.npz``, ``params_gen<N>.npz``)
and read by fine-tuning (``train.init_params``), lineage and evaluation. Readable with
``np.load(path)`` alone (no pickle); written world-readable (0644) so a shared file can be
used by others.
"""

from __future__ import annotations

import json
import os
import tempfile
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from hzd_mjx.runs.errors import CheckpointError

PORTABLE_FORMAT_VERSION = "hzd_mjx.params/1"
_FILE_MODE = 0o644


def save_params_portable(
    path: str | os.PathLike, flat_params: np.ndarray, meta: Mapping[str, Any] | None = None
) -> Path:
    """Writes ``flat_params`` [D] and JSON ``meta`` to an ``.npz`` file (atomic replace).

    Keys in the archive: ``params`` ([D] array, dtype preserved), ``meta_json`` (0-d str),
    ``format`` (0-d str). Loadable with plain ``np.load(path)`` (no pickle).

    Args:
      path: output file path (used verbatim; conventionally ends in ``.npz``).
      flat_params: 1-D parameter vector (jax or numpy array).
      meta: JSON-serialisable dict (e.g. config, fingerprint, generation, fitness).

    Returns:
      The written path.
    """
    path = Path(path)
    params = np.asarray(flat_params)
    if params.ndim != 1:
        raise ValueError(f"flat_params must be 1-D [D], got shape {params.shape}")
    try:
        meta_json = json.dumps(dict(meta or {}))
    except (TypeError, ValueError) as e:
        raise CheckpointError(f"parameter metadata is not JSON-serialisable: {e}") from e
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez(
                f,
                params=params,
                meta_json=np.array(meta_json),
                format=np.array(PORTABLE_FORMAT_VERSION),
            )
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, _FILE_MODE)  # mkstemp creates 0600
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def load_params_portable(
    path: str | os.PathLike, expected_dim: int | None = None
) -> tuple[np.ndarray, dict[str, Any]]:
    """Reads a file written by :func:`save_params_portable`.

    Args:
      path: ``.npz`` file path.
      expected_dim: if given, the parameter vector must have shape [expected_dim].

    Returns:
      (params [D] numpy array, meta dict).

    Raises:
      CheckpointError: missing file, not a valid npz, missing keys, bad shape, non-finite
        parameters, bad JSON.
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"no parameter file at {path}")
    if not zipfile.is_zipfile(path):  # np.load would try pickle and suggest allow_pickle
        raise CheckpointError(
            f"{path} is corrupt or not an .npz file (a portable parameter file, e.g. a "
            "run's params.npz): it is not a zip archive"
        )
    try:
        with np.load(path, allow_pickle=False) as z:
            keys = set(z.files)
            missing = sorted({"params", "meta_json"} - keys)
            if missing:
                raise CheckpointError(
                    f"{path} is not a portable parameter file: missing keys {missing} "
                    f"(found {sorted(keys)})"
                )
            params = np.array(z["params"])
            meta_json = str(z["meta_json"][()])
    except CheckpointError:
        raise
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as e:
        raise CheckpointError(
            f"{path} is corrupt or not an .npz file: {type(e).__name__}: {e}"
        ) from e
    if params.ndim != 1:
        raise CheckpointError(f"{path}: 'params' must be 1-D [D], got shape {params.shape}")
    if not np.all(np.isfinite(params)):
        bad = int(np.sum(~np.isfinite(params)))
        raise CheckpointError(f"{path}: {bad} of {params.shape[0]} parameters are not finite")
    if expected_dim is not None and params.shape != (expected_dim,):
        raise CheckpointError(
            f"{path}: 'params' has shape {params.shape}, expected ({expected_dim},)"
        )
    try:
        meta = json.loads(meta_json)
    except json.JSONDecodeError as e:
        raise CheckpointError(f"{path}: 'meta_json' is not valid JSON: {e}") from e
    if not isinstance(meta, dict):
        raise CheckpointError(f"{path}: 'meta_json' must encode a JSON object")
    return params, meta

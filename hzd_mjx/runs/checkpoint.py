"""Checkpointing of the whole training state (host-side only, no jit).

Two formats:

* :class:`CheckpointManager` - a thin wrapper around ``orbax.checkpoint.CheckpointManager`` that
  saves an arbitrary pytree of arrays (ES state, optax state, PRNG keys, counters, ...) together
  with a JSON metadata dict (resolved training config, config fingerprint, ...) under
  ``<directory>/<step>/{state,meta}``, keeping the last ``max_to_keep`` steps. Orbax writes each
  step into a temporary directory and renames it when complete, so a crash mid-save never
  produces a half-written step directory. On top of that this module stores, per leaf, the
  path, shape, dtype and SHA-256 of the saved bytes, and verifies them on restore, so any
  truncation / corruption / target mismatch is reported as a :class:`CheckpointError` naming
  the step directory (and the leaf where possible).

* :func:`save_params_portable` / :func:`load_params_portable` (`hzd_mjx.runs.portable`,
  re-exported here) - a dependency-free ``.npz`` with a flat parameter vector and a JSON
  metadata string, for exporting policies.

Typical use::

    ckpt = CheckpointManager(run_dir / "checkpoints", max_to_keep=3)
    ckpt.save(step, train_state, {"config": cfg_dict, "config_fingerprint": fp})
    ...
    if ckpt.latest_step() is not None:
        train_state, meta = ckpt.restore(target=train_state, expected_fingerprint=fp,
                                         expected_config=cfg_dict)
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import jax
import numpy as np
import orbax.checkpoint as ocp

from hzd_mjx.runs.errors import CheckpointError
from hzd_mjx.runs.fingerprint import config_diff, describe_diff
from hzd_mjx.runs.portable import load_params_portable, save_params_portable

__all__ = [
    "CheckpointError",
    "CheckpointManager",
    "load_params_portable",
    "save_params_portable",
]

_log = logging.getLogger(__name__)

PyTree = Any

FORMAT_VERSION = "hzd_mjx.checkpoint/1"
_STATE_ITEM = "state"
_META_ITEM = "meta"
#: Keys of the user metadata holding the resolved config and its fingerprint.
_CONFIG_KEY = "config"
_FINGERPRINT_KEY = "config_fingerprint"


def _leaf_bytes(x: Any) -> np.ndarray:
    if isinstance(x, jax.Array) and jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key):
        x = jax.random.key_data(x)
    return np.ascontiguousarray(np.asarray(x))


def _leaf_records(tree: PyTree) -> list[dict[str, Any]]:
    """[{path, shape, dtype, sha256}] for every leaf, in flatten order."""
    records = []
    for path, leaf in jax.tree_util.tree_flatten_with_path(tree)[0]:
        dtype = str(leaf.dtype) if hasattr(leaf, "dtype") else type(leaf).__name__
        arr = _leaf_bytes(leaf)
        records.append(
            {
                "path": jax.tree_util.keystr(path),
                "shape": list(np.shape(leaf)),
                "dtype": dtype,
                "sha256": hashlib.sha256(arr.tobytes()).hexdigest(),
            }
        )
    return records


def _check_target(target: PyTree, records: list[dict[str, Any]], where: str) -> None:
    """Raises if the target's leaf paths / shapes / dtypes differ from the stored records."""
    stored = {r["path"]: r for r in records}
    wanted = {}
    for path, leaf in jax.tree_util.tree_flatten_with_path(target)[0]:
        wanted[jax.tree_util.keystr(path)] = leaf
    missing = sorted(stored.keys() - wanted.keys())
    extra = sorted(wanted.keys() - stored.keys())
    if missing or extra:
        raise CheckpointError(
            f"checkpoint {where} does not match the restore target structure: "
            f"leaves only in checkpoint={missing[:10]}, only in target={extra[:10]}"
        )
    for p, leaf in wanted.items():
        r = stored[p]
        shape = list(np.shape(leaf))
        dtype = str(leaf.dtype) if hasattr(leaf, "dtype") else None
        if shape != r["shape"] or (dtype is not None and dtype != r["dtype"]):
            raise CheckpointError(
                f"checkpoint {where}: leaf {p} is stored as {r['dtype']}{r['shape']} but the "
                f"restore target expects {dtype}{shape}"
            )


def _verify_records(restored: PyTree, records: list[dict[str, Any]], where: str) -> None:
    got = _leaf_records(restored)
    if len(got) != len(records):
        raise CheckpointError(
            f"checkpoint {where} is corrupt: restored {len(got)} leaves, recorded {len(records)}"
        )
    by_path = {r["path"]: r for r in got}
    if by_path.keys() == {r["path"] for r in records}:
        for r in records:
            if by_path[r["path"]]["sha256"] != r["sha256"]:
                raise CheckpointError(
                    f"checkpoint {where} is corrupt: checksum mismatch for leaf {r['path']}"
                )
    else:  # restored without a target: containers may differ (e.g. NamedTuple -> dict)
        key = lambda r: (r["sha256"], tuple(r["shape"]))  # noqa: E731
        if sorted(map(key, got)) != sorted(map(key, records)):
            raise CheckpointError(f"checkpoint {where} is corrupt: leaf checksums do not match")


def _short(e: BaseException, limit: int = 400) -> str:
    """``Type: message`` truncated (tensorstore errors embed very long JSON specs)."""
    msg = f"{type(e).__name__}: {e}"
    return msg if len(msg) <= limit else msg[:limit] + " ...[truncated; see __cause__]"


def _abstract(tree: PyTree) -> PyTree:
    """Converts concrete arrays to ShapeDtypeStruct (keeps existing abstract leaves)."""
    return jax.tree_util.tree_map(ocp.utils.to_shape_dtype_struct, tree)


class CheckpointManager:
    """Keeps the last ``max_to_keep`` training-state checkpoints in ``directory``.

    Layout: ``<directory>/<step>/state`` (orbax pytree) and ``<directory>/<step>/meta`` (JSON:
    ``{"format", "user": <metadata>, "leaves": [...]}``).

    Note: orbax's ``max_to_keep`` drops the *oldest saved* steps (save order), not the lowest
    step numbers.

    Args:
      directory: checkpoint root (created on the first ``save``; never created by ``restore``).
      max_to_keep: number of most recent checkpoints kept (``None`` keeps all).
    """

    def __init__(self, directory: str | os.PathLike, max_to_keep: int | None = 3) -> None:
        if max_to_keep is not None and max_to_keep < 1:
            raise ValueError(f"max_to_keep must be >= 1 or None, got {max_to_keep}")
        self.directory = Path(directory).absolute()
        self.max_to_keep = max_to_keep
        self.last_skipped_steps: list[int] = []
        self._mngr: ocp.CheckpointManager | None = None

    def _manager(self, create: bool) -> ocp.CheckpointManager | None:
        if self._mngr is None:
            if not self.directory.is_dir():
                if not create:
                    return None
                self.directory.mkdir(parents=True, exist_ok=True)
            options = ocp.CheckpointManagerOptions(
                max_to_keep=self.max_to_keep,
                create=False,
                enable_async_checkpointing=False,
            )
            self._mngr = ocp.CheckpointManager(
                self.directory, options=options, item_names=(_STATE_ITEM, _META_ITEM)
            )
        return self._mngr

    def _step_dir(self, step: int) -> Path:
        return self.directory / str(step)

    def all_steps(self) -> list[int]:
        """Sorted step numbers currently on disk (re-read from the directory)."""
        mngr = self._manager(create=False)
        if mngr is None:
            return []
        mngr.reload()
        return sorted(int(s) for s in mngr.all_steps())

    def latest_step(self) -> int | None:
        """Highest step on disk, or None if there is no checkpoint."""
        steps = self.all_steps()
        return steps[-1] if steps else None

    def save(
        self,
        step: int,
        state_pytree: PyTree,
        metadata: Mapping[str, Any] | None = None,
        *,
        overwrite: bool = False,
    ) -> Path:
        """Saves ``state_pytree`` and JSON ``metadata`` as checkpoint ``step``.

        Args:
          step: non-negative integer step (e.g. the ES generation).
          state_pytree: pytree of jax/numpy arrays (typed PRNG keys are supported).
          metadata: JSON-serialisable dict (e.g. ``{"config": {...}, "config_fingerprint": ..}``).
          overwrite: replace an existing checkpoint with the same step (deleted first, so this
            is not atomic); otherwise an existing step raises CheckpointError.

        Returns:
          The step directory path (complete once this returns).
        """
        step = int(step)
        if step < 0:
            raise ValueError(f"step must be >= 0, got {step}")
        metadata = dict(metadata or {})
        try:
            json.dumps(metadata)
        except (TypeError, ValueError) as e:
            raise CheckpointError(f"checkpoint metadata is not JSON-serialisable: {e}") from e
        meta = {"format": FORMAT_VERSION, "user": metadata, "leaves": _leaf_records(state_pytree)}
        mngr = self._manager(create=True)
        assert mngr is not None
        if step in self.all_steps():
            if not overwrite:
                raise CheckpointError(
                    f"checkpoint for step {step} already exists in {self.directory} "
                    "(pass overwrite=True to replace it)"
                )
            mngr.wait_until_finished()
            mngr.delete(step)
        args = ocp.args.Composite(
            **{
                _STATE_ITEM: ocp.args.StandardSave(state_pytree),
                _META_ITEM: ocp.args.JsonSave(meta),
            }
        )
        # force=True: orbax would otherwise silently skip steps <= its latest step.
        mngr.save(step, args=args, force=True)
        mngr.wait_until_finished()
        return self._step_dir(step)

    def read_metadata(self, step: int | None = None) -> dict[str, Any]:
        """Returns the user metadata dict of ``step`` (default: latest) without loading arrays."""
        step = self._resolve_step(step)
        return self._read_meta(step)["user"]

    def restore(
        self,
        step: int | None = None,
        target: PyTree | None = None,
        *,
        expected_fingerprint: str | None = None,
        expected_config: Mapping[str, Any] | None = None,
        allow_fallback: bool = False,
    ) -> tuple[PyTree, dict[str, Any]]:
        """Restores ``(state, metadata)``.

        Args:
          step: step to restore; None = latest.
          target: pytree with the same structure as the saved state; leaves may be concrete
            arrays or ``jax.ShapeDtypeStruct`` (with shardings, for multi-device placement).
            With a target the result has the target's containers (e.g. optax NamedTuples);
            without, orbax returns plain dicts/lists.
          expected_fingerprint: if given, the stored ``metadata["config_fingerprint"]`` must
            equal it.
          expected_config: if given, it is compared with ``metadata["config"]`` and the
            differing keys are named in the error (if no fingerprint is given, configs are
            compared directly).
          allow_fallback: only with ``step=None``: if the latest checkpoint is unreadable or
            corrupt, try older steps (newest first); skipped steps are recorded in
            ``self.last_skipped_steps``. Config mismatches never fall back.

        Returns:
          (state pytree, user metadata dict).

        Raises:
          CheckpointError: no checkpoint / step missing / corrupt or truncated / target
            mismatch / config fingerprint mismatch.
        """
        self.last_skipped_steps = []
        if step is not None or not allow_fallback:
            return self._restore_step(
                self._resolve_step(step), target, expected_fingerprint, expected_config
            )
        steps = self.all_steps()
        if not steps:
            raise CheckpointError(f"no checkpoint found in {self.directory}")
        errors = []
        for s in reversed(steps):
            try:
                result = self._restore_step(s, target, expected_fingerprint, expected_config)
            except _ConfigMismatchError:
                raise
            except CheckpointError as e:
                _log.warning("skipping unreadable checkpoint step %d: %s", s, e)
                errors.append(f"step {s}: {e}")
                self.last_skipped_steps.append(s)
                continue
            return result
        raise CheckpointError(
            f"no restorable checkpoint in {self.directory}; tried: " + " | ".join(errors)
        )

    def close(self) -> None:
        """Waits for pending saves and releases orbax resources."""
        if self._mngr is not None:
            self._mngr.wait_until_finished()
            self._mngr.close()
            self._mngr = None

    def __enter__(self) -> CheckpointManager:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _resolve_step(self, step: int | None) -> int:
        steps = self.all_steps()
        if not steps:
            raise CheckpointError(f"no checkpoint found in {self.directory}")
        if step is None:
            return steps[-1]
        if int(step) not in steps:
            raise CheckpointError(
                f"no checkpoint for step {step} in {self.directory} (available: {steps})"
            )
        return int(step)

    def _read_meta(self, step: int) -> dict[str, Any]:
        mngr = self._manager(create=False)
        where = str(self._step_dir(step))
        if mngr is None:
            raise CheckpointError(f"no checkpoint found in {self.directory}")
        try:
            out = mngr.restore(
                step, args=ocp.args.Composite(**{_META_ITEM: ocp.args.JsonRestore()})
            )
            meta = out[_META_ITEM]
        except Exception as e:  # orbax/json/tensorstore errors have no common base class
            raise CheckpointError(
                f"checkpoint {where} is corrupt or truncated (cannot read metadata): {_short(e)}"
            ) from e
        if not isinstance(meta, dict) or meta.get("format") != FORMAT_VERSION:
            raise CheckpointError(
                f"checkpoint {where} has unrecognised metadata (expected format {FORMAT_VERSION})"
            )
        return meta

    def _check_config(
        self,
        user: Mapping[str, Any],
        expected_fingerprint: str | None,
        expected_config: Mapping[str, Any] | None,
        where: str,
    ) -> None:
        stored_cfg = user.get(_CONFIG_KEY)
        if expected_fingerprint is not None:
            stored_fp = user.get(_FINGERPRINT_KEY)
            if stored_fp != expected_fingerprint:
                detail = ""
                if isinstance(stored_cfg, Mapping) and expected_config is not None:
                    detail = "; " + describe_diff(stored_cfg, expected_config)
                raise _ConfigMismatchError(
                    f"checkpoint {where} was written with config fingerprint {stored_fp!r} but "
                    f"{expected_fingerprint!r} was expected{detail}"
                )
        elif expected_config is not None:
            if not isinstance(stored_cfg, Mapping):
                raise _ConfigMismatchError(
                    f"checkpoint {where} has no stored config under {_CONFIG_KEY!r}"
                )
            if config_diff(stored_cfg, expected_config):
                raise _ConfigMismatchError(
                    f"checkpoint {where} config differs from the expected config; "
                    + describe_diff(stored_cfg, expected_config)
                )

    def _restore_step(
        self,
        step: int,
        target: PyTree | None,
        expected_fingerprint: str | None,
        expected_config: Mapping[str, Any] | None,
    ) -> tuple[PyTree, dict[str, Any]]:
        where = str(self._step_dir(step))
        meta = self._read_meta(step)
        user = meta.get("user", {})
        self._check_config(user, expected_fingerprint, expected_config, where)
        records = meta.get("leaves", [])
        if target is not None:
            _check_target(target, records, where)
            restore_arg = ocp.args.StandardRestore(_abstract(target))
        else:
            restore_arg = ocp.args.StandardRestore()
        mngr = self._manager(create=False)
        assert mngr is not None
        try:
            out = mngr.restore(step, args=ocp.args.Composite(**{_STATE_ITEM: restore_arg}))
            state = out[_STATE_ITEM]
        except Exception as e:  # orbax/json/tensorstore errors have no common base class
            raise CheckpointError(
                f"checkpoint {where} is corrupt or truncated (cannot read state): {_short(e)}"
            ) from e
        _verify_records(state, records, where)
        return state, user


class _ConfigMismatchError(CheckpointError):
    """Config fingerprint / config mismatch (never triggers a fallback)."""

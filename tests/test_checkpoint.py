"""Tests for hzd_mjx.runs.checkpoint (host-side, tmp_path)."""

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from hzd_mjx.runs.checkpoint import (
    CheckpointError,
    CheckpointManager,
    load_params_portable,
    save_params_portable,
)
from hzd_mjx.runs.fingerprint import config_diff, config_fingerprint

CONFIG = {"es": {"population_size": 64, "sigma": 0.05}, "env": {"name": "cassie", "dt": 0.002}}


def _state(seed: int = 0, dim: int = 37):
    key = jax.random.PRNGKey(seed)
    mean = jax.random.normal(key, (dim,), jnp.float32)
    opt = optax.adam(1e-2)
    opt_state = opt.init(mean)
    _, opt_state = opt.update(mean * 0.3, opt_state, mean)  # non-trivial mu/nu/count
    return {
        "mean": mean,
        "generation": jnp.int32(seed + 5),
        "key": jax.random.key_data(jax.random.fold_in(key, 1)),  # uint32[2]
        "opt_state": opt_state,
        "nested": {"best": jnp.float32(-1.5), "hist": jnp.arange(4, dtype=jnp.float32)},
    }


def _meta(config=CONFIG):
    return {"config": config, "config_fingerprint": config_fingerprint(config), "note": "x"}


def _assert_bit_identical(a, b):
    la, ta = jax.tree_util.tree_flatten(a)
    lb, tb = jax.tree_util.tree_flatten(b)
    assert ta == tb
    for x, y in zip(la, lb, strict=True):
        x, y = np.asarray(x), np.asarray(y)
        assert x.dtype == y.dtype and x.shape == y.shape
        assert x.tobytes() == y.tobytes()


def test_roundtrip_bit_identical(tmp_path):
    state = _state()
    with CheckpointManager(tmp_path / "ck", max_to_keep=2) as ckpt:
        assert ckpt.latest_step() is None
        ckpt.save(10, state, _meta())
        assert ckpt.latest_step() == 10
    # a fresh manager (as after a process restart) restores with a concrete target
    ckpt = CheckpointManager(tmp_path / "ck")
    restored, meta = ckpt.restore(target=jax.tree_util.tree_map(jnp.zeros_like, state))
    _assert_bit_identical(restored, state)
    assert isinstance(restored["opt_state"][0], optax.ScaleByAdamState)
    assert restored["key"].dtype == jnp.uint32
    assert meta == _meta()
    # abstract target (ShapeDtypeStruct) works too, and metadata is readable on its own
    abstract = jax.tree_util.tree_map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype), state)
    restored2, _ = ckpt.restore(
        10, target=abstract, expected_fingerprint=_meta()["config_fingerprint"]
    )
    _assert_bit_identical(restored2, state)
    assert ckpt.read_metadata()["note"] == "x"
    ckpt.close()


def test_typed_prng_key_roundtrip(tmp_path):
    state = {"key": jax.random.key(3), "x": jnp.ones(3)}
    with CheckpointManager(tmp_path) as ckpt:
        ckpt.save(0, state, {})
        restored, _ = ckpt.restore(target=state)
    np.testing.assert_array_equal(
        jax.random.key_data(restored["key"]), jax.random.key_data(state["key"])
    )


def test_keep_last_k(tmp_path):
    d = tmp_path / "ck"
    with CheckpointManager(d, max_to_keep=3) as ckpt:
        for step in range(0, 60, 10):
            ckpt.save(step, _state(step), _meta())
        assert ckpt.all_steps() == [30, 40, 50]
    step_dirs = sorted(int(p.name) for p in d.iterdir() if p.is_dir() and p.name.isdigit())
    assert step_dirs == [30, 40, 50]
    assert not [p for p in d.iterdir() if "tmp" in p.name]


def test_existing_step_is_not_silently_overwritten(tmp_path):
    with CheckpointManager(tmp_path) as ckpt:
        ckpt.save(1, _state(0), _meta())
        with pytest.raises(CheckpointError, match="already exists"):
            ckpt.save(1, _state(1), _meta())
        ckpt.save(1, _state(1), _meta(), overwrite=True)
        restored, _ = ckpt.restore(target=_state(0))
    _assert_bit_identical(restored, _state(1))


def test_missing_directory_raises_with_path(tmp_path):
    d = tmp_path / "does_not_exist"
    ckpt = CheckpointManager(d)
    assert ckpt.latest_step() is None
    with pytest.raises(CheckpointError, match="no checkpoint found in") as ei:
        ckpt.restore(target=_state())
    assert str(d) in str(ei.value)
    assert not d.exists()  # restore never creates the directory
    # an existing directory without the requested step
    with CheckpointManager(tmp_path / "b") as ckpt:
        ckpt.save(1, _state(), _meta())
        with pytest.raises(CheckpointError, match="no checkpoint for step 7"):
            ckpt.restore(7)


def _damage(step_dir: Path, damage: str) -> list[Path]:
    """Damages a step directory; returns the damaged files.

    `*_data` damages every OCDBT data file (`d/*`): a step holds several of equal size, and
    some are b-tree nodes that a later merge superseded, so damaging a single one (say, the
    largest) sometimes hits bytes that no restore reads."""
    if damage == "delete_meta":
        victim = step_dir / "meta" / "metadata"
        victim.unlink()
        return [victim]
    if damage.endswith("_index"):
        victims = [step_dir / "state" / "_METADATA"]  # orbax's pytree structure/index file
    else:  # the OCDBT data files holding the b-tree and the array bytes
        victims = [p for p in (step_dir / "state").rglob("d/*") if p.is_file()]
        assert victims, sorted(str(p) for p in step_dir.rglob("*"))
    for victim in victims:
        data = bytearray(victim.read_bytes())
        if damage.startswith("truncate"):
            victim.write_bytes(bytes(data[: len(data) // 2]))
        else:
            data[len(data) // 2] ^= 0xFF
            victim.write_bytes(bytes(data))
    return victims


# orbax/tensorstore leave an un-awaited callback behind when a read fails ("Event loop is closed").
@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")
@pytest.mark.parametrize(
    "damage", ["truncate_data", "flip_data", "truncate_index", "flip_index", "delete_meta"]
)
def test_corrupt_latest_raises_and_older_still_restores(tmp_path, damage):
    d = tmp_path / "ck"
    with CheckpointManager(d, max_to_keep=3) as ckpt:
        ckpt.save(1, _state(1), _meta())
        ckpt.save(2, _state(2), _meta())
    latest = d / "2"
    _damage(latest, damage)

    ckpt = CheckpointManager(d, max_to_keep=3)
    assert ckpt.latest_step() == 2
    with pytest.raises(CheckpointError, match="corrupt") as ei:
        ckpt.restore(target=_state())
    assert str(latest) in str(ei.value)
    # the older checkpoint is untouched and restores bit-identically
    restored, meta = ckpt.restore(1, target=_state())
    _assert_bit_identical(restored, _state(1))
    assert meta["config_fingerprint"] == config_fingerprint(CONFIG)
    # opt-in fallback picks the newest good step and reports the skipped one
    restored, _ = ckpt.restore(target=_state(), allow_fallback=True)
    _assert_bit_identical(restored, _state(1))
    assert ckpt.last_skipped_steps == [2]
    ckpt.close()


def test_checksum_catches_silent_value_change(tmp_path):
    """A checkpoint whose arrays no longer match the recorded digests is rejected."""
    import json

    d = tmp_path / "ck"
    with CheckpointManager(d) as ckpt:
        ckpt.save(3, _state(), _meta())
    meta_file = d / "3" / "meta" / "metadata"
    meta = json.loads(meta_file.read_text())
    meta["leaves"][0]["sha256"] = "0" * 64
    meta_file.write_text(json.dumps(meta))
    with pytest.raises(CheckpointError, match="checksum mismatch"):
        CheckpointManager(d).restore(target=_state())


def test_target_shape_mismatch_names_leaf(tmp_path):
    with CheckpointManager(tmp_path) as ckpt:
        ckpt.save(0, _state(dim=37), _meta())
        with pytest.raises(CheckpointError, match=r"\['mean'\]"):
            ckpt.restore(target=_state(dim=40))


def test_fingerprint_mismatch_names_keys(tmp_path):
    with CheckpointManager(tmp_path) as ckpt:
        ckpt.save(5, _state(), _meta())
        other = {**CONFIG, "es": {**CONFIG["es"], "sigma": 0.1}}
        with pytest.raises(CheckpointError, match="fingerprint") as ei:
            ckpt.restore(
                target=_state(),
                expected_fingerprint=config_fingerprint(other),
                expected_config=other,
            )
        assert "es.sigma" in str(ei.value) and "env.name" not in str(ei.value)
        # config-only comparison, and fallback does not mask a mismatch
        with pytest.raises(CheckpointError, match="es.sigma"):
            ckpt.restore(target=_state(), expected_config=other, allow_fallback=True)
        # the matching fingerprint passes
        ckpt.restore(target=_state(), expected_fingerprint=config_fingerprint(CONFIG))


def test_config_fingerprint_and_diff():
    assert config_fingerprint({"a": 1, "b": [1, 2]}) == config_fingerprint({"b": (1, 2), "a": 1})
    assert config_fingerprint({"a": 1}) != config_fingerprint({"a": 2})
    assert config_diff({"a": {"x": 1, "y": 2}}, {"a": {"x": 1, "y": 3}, "z": 0}) == ["a.y", "z"]


def test_metadata_must_be_json(tmp_path):
    with CheckpointManager(tmp_path) as ckpt:
        with pytest.raises(CheckpointError, match="JSON"):
            ckpt.save(0, _state(), {"bad": object()})
        assert ckpt.latest_step() is None


def test_portable_npz_roundtrip(tmp_path):
    params = np.random.default_rng(0).standard_normal(123).astype(np.float32)
    meta = {"config_fingerprint": "abc", "generation": 7, "fitness": 1.25}
    path = save_params_portable(tmp_path / "sub" / "policy.npz", params, meta)
    loaded, meta2 = load_params_portable(path, expected_dim=123)
    assert loaded.dtype == np.float32 and loaded.tobytes() == params.tobytes()
    assert meta2 == meta
    # also readable with plain numpy, no pickle
    with np.load(path, allow_pickle=False) as z:
        assert set(z.files) >= {"params", "meta_json"}
    assert [p.name for p in path.parent.iterdir()] == ["policy.npz"]  # no temp leftovers
    # jax arrays are accepted
    save_params_portable(tmp_path / "j.npz", jnp.asarray(params), {})
    np.testing.assert_array_equal(load_params_portable(tmp_path / "j.npz")[0], params)


def test_portable_npz_errors(tmp_path):
    with pytest.raises(CheckpointError, match="no parameter file"):
        load_params_portable(tmp_path / "missing.npz")
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"not a zip file at all")
    with pytest.raises(CheckpointError, match="corrupt or not an .npz"):
        load_params_portable(garbage)
    wrong_keys = tmp_path / "wrong.npz"
    np.savez(wrong_keys, weights=np.zeros(3))
    with pytest.raises(CheckpointError, match="missing keys"):
        load_params_portable(wrong_keys)
    two_d = tmp_path / "twod.npz"
    np.savez(two_d, params=np.zeros((2, 3)), meta_json=np.array("{}"))
    with pytest.raises(CheckpointError, match="1-D"):
        load_params_portable(two_d)
    ok = save_params_portable(tmp_path / "ok.npz", np.zeros(4), {})
    with pytest.raises(CheckpointError, match=r"expected \(5,\)"):
        load_params_portable(ok, expected_dim=5)
    truncated = tmp_path / "trunc.npz"
    truncated.write_bytes(ok.read_bytes()[:50])
    with pytest.raises(CheckpointError, match="corrupt"):
        load_params_portable(truncated)
    with pytest.raises(ValueError, match="1-D"):
        save_params_portable(tmp_path / "x.npz", np.zeros((2, 2)), {})
    text = tmp_path / "params.txt"
    text.write_text("0.1 0.2 0.3\n")
    with pytest.raises(CheckpointError, match="not a zip archive") as err:
        load_params_portable(text)
    assert "allow_pickle" not in str(err.value)
    nan = save_params_portable(tmp_path / "nan.npz", np.array([0.0, np.nan, 1.0]), {})
    with pytest.raises(CheckpointError, match="1 of 3 parameters are not finite"):
        load_params_portable(nan)


def test_portable_npz_is_readable_by_others(tmp_path):
    path = save_params_portable(tmp_path / "params.npz", np.zeros(3), {})
    assert path.stat().st_mode & 0o777 == 0o644

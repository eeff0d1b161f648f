"""Shared fixtures: compiled functions are built once per session (MJX compiles slowly on CPU).

JAX's persistent compilation cache (``$HZD_MJX_JAX_CACHE``, default ``~/.cache/hzd_mjx/jax``)
makes reruns on the same machine cheaper; a fresh CI machine just compiles.
"""

import os

os.environ.setdefault("JAX_PLATFORMS", "cpu")
# Most of XLA's optimisation off (LLVM at -O0, no expensive passes): on 2 CPU cores a cold
# compile of the MJX step takes about a third less time and the tests spend most of theirs
# compiling; the compiled code runs about 3x slower and rounds differently (about 1e-6
# relative). Set before JAX starts, so the tests' subprocesses inherit it too; a test that
# compares with numbers the default build made asks for `default_xla`.
os.environ.setdefault("JAX_DISABLE_MOST_OPTIMIZATIONS", "1")

import jax  # noqa: E402
import pytest  # noqa: E402

import hzd_mjx  # noqa: E402, F401  (first: it keeps MJX's notice about Warp quiet)

jax.config.update(
    "jax_compilation_cache_dir",
    os.environ.get("HZD_MJX_JAX_CACHE", os.path.expanduser("~/.cache/hzd_mjx/jax")),
)
jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)


@pytest.fixture(scope="session")
def mj_model():
    from hzd_mjx.cassie.model import load_mj_model

    return load_mj_model("mjx")


@pytest.fixture(scope="session")
def env():
    from hzd_mjx.cassie.env import make_env

    return make_env({"command.resample_times_s": (2.5,)})


@pytest.fixture(scope="session")
def jit_env(env):
    """(reset, step) jitted once for the session."""
    return jax.jit(env.reset), jax.jit(env.step)


@pytest.fixture(scope="session")
def batched_env(env):
    """vmapped (reset, step) over a batch, jitted once."""
    return jax.jit(jax.vmap(env.reset)), jax.jit(jax.vmap(env.step))


@pytest.fixture
def default_xla():
    """XLA's full optimisation for one test, the build that made a stored reference: every
    executable compiled so far in this process is dropped before, and every one compiled in
    the test after, so none crosses over (the on-disk cache keeps the two builds apart)."""
    before = os.environ.get("JAX_DISABLE_MOST_OPTIMIZATIONS", "0").lower() in ("1", "true")
    jax.clear_caches()
    jax.config.update("jax_disable_most_optimizations", False)
    try:
        yield
    finally:
        jax.clear_caches()
        jax.config.update("jax_disable_most_optimizations", before)

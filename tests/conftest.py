"""Shared fixtures: compiled functions are built once per session (MJX compiles slowly on CPU).

JAX's persistent compilation cache (``$HZD_MJX_JAX_CACHE``, default ``~/.cache/hzd_mjx/jax``)
makes reruns on the same machine cheaper; a fresh CI machine just compiles.
"""

import os

os.environ.setdefault("JAX_PLATFORMS", "cpu")
# HZD_MJX_TESTS_DEFAULT_XLA=1 runs the tests with JAX's and XLA's defaults instead.
_DEFAULT_BUILD = os.environ.get("HZD_MJX_TESTS_DEFAULT_XLA") == "1"
# Most of XLA's optimisation off (LLVM at -O0, no expensive passes) and its CPU fusion
# emitters (MLIR) off in favour of the older LLVM-IR ones: on 2 CPU cores a cold compile of
# the batched MJX step takes about 11 s instead of 27 s, and the tests spend most of their
# time compiling; the compiled code runs about 2.5x slower and rounds differently (about
# 1e-6 relative; a test comparing with stored numbers keeps a reference for each build).
# Set before JAX starts, so the tests' subprocesses inherit them.
_FAST_COMPILE_FLAG = "--xla_cpu_use_fusion_emitters=false"
if not _DEFAULT_BUILD:
    os.environ.setdefault("JAX_DISABLE_MOST_OPTIMIZATIONS", "1")
    if _FAST_COMPILE_FLAG not in os.environ.get("XLA_FLAGS", ""):
        os.environ["XLA_FLAGS"] = f"{os.environ.get('XLA_FLAGS', '')} {_FAST_COMPILE_FLAG}".strip()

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

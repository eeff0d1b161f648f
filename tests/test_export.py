"""The ONNX export: the converter, the state layout, the shipped policy's controller against
the jitted one in the full C MuJoCo model, and the deployment loop without JAX."""

import json
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from flax import struct

ort = pytest.importorskip("onnxruntime")  # the `export` extra (part of `dev`, so CI has it)

from hzd_mjx import deploy  # noqa: E402
from hzd_mjx.cassie import sensors, termination  # noqa: E402
from hzd_mjx.evaluation.engines import CMujocoEngine  # noqa: E402
from hzd_mjx.evaluation.inputs import load_inputs  # noqa: E402
from hzd_mjx.evaluation.metrics import tracking_errors  # noqa: E402
from hzd_mjx.export import __main__ as cli  # noqa: E402
from hzd_mjx.export import layout  # noqa: E402
from hzd_mjx.export.bundle import export_run  # noqa: E402
from hzd_mjx.export.jaxpr_onnx import UnsupportedPrimitive, to_onnx  # noqa: E402

RUN = Path(__file__).resolve().parents[1] / "experiments" / "paper_h200_tracking_23min"
#: Torque agreement of ONNX Runtime and XLA (N·m). XLA fuses a product and a sum into one
#: FMA (one rounding, `multiply_add_fusion` in the HLO) and has its own exp; ONNX has no
#: FMA operator, so the two float32 programs round differently. One rounding of a joint
#: target near 1 rad (1.2e-7 rad) times the knee gain of 1000 N·m/rad is 1.2e-4 N·m; the
#: shipped policy's 20 s episode measured at most 4.8e-4 N·m.
TORQUE_ATOL_NM = 1e-3


@pytest.fixture(scope="session")
def exported(tmp_path_factory):
    """The shipped policy exported once per session: (folder, controller.json)."""
    out = tmp_path_factory.mktemp("onnx")
    return out, export_run(RUN, out_dir=out, log=lambda m: None)


def _run(model_bytes, feeds):
    sess = ort.InferenceSession(model_bytes, providers=["CPUExecutionProvider"])
    return sess.run(None, feeds)


def test_converter_matches_jax_on_mixed_primitives():
    """Gathers, scatters, dots, stacks, splits, selects, reductions, integer arithmetic and
    transcendental functions convert and agree with the jitted function."""
    w = np.linspace(-1.0, 1.0, 12, dtype=np.float32).reshape(3, 4)

    def fn(x, k):
        y = jnp.tanh(x[jnp.array([2, 0, 1])] @ w)  # gather, dot_general
        z = jnp.zeros(4).at[1].set(x[0]).at[jnp.array([2, 3])].set(x[1:])  # scatters
        a, b = jnp.split(y * z, 2)
        s = jnp.stack([jnp.arctan2(x[0], x[1]), jnp.arcsin(x[2] / 4.0), (x[0] ** 3)])
        m = jnp.where(k % 3 == 1, jnp.clip(a, -0.1, 0.1), b).sum() + jnp.min(s)
        return [m, s, jnp.remainder(k - 7, 3), jax.nn.sigmoid(y).reshape(2, 2)]

    args = [np.array([0.3, -1.2, 2.5], np.float32), np.array(4, np.int32)]
    model = to_onnx(fn, args, ["x", "k"], ["m", "s", "r", "y"])
    got = _run(model.SerializeToString(), {"x": args[0], "k": args[1]})
    for g, e in zip(got, jax.jit(fn)(*args), strict=True):
        np.testing.assert_allclose(g, np.asarray(e), rtol=1e-6, atol=1e-6)


def test_select_computes_only_the_selected_case():
    """A where on a scalar predicate with enough work behind a case becomes an If; both
    branches give the jitted results."""

    def fn(take, x):
        heavy = x
        for i in range(12):
            heavy = jnp.sin(heavy) * (1.0 + 0.1 * i)
        return [jnp.where(take, heavy, x), jnp.where(take, heavy.sum(), 0.0)]

    x = np.linspace(-1.0, 1.0, 5, dtype=np.float32)
    model = to_onnx(fn, [np.array(True), x], ["take", "x"], ["y", "s"])
    assert [n.op_type for n in model.graph.node].count("If") == 1
    for take in (True, False):
        got = _run(model.SerializeToString(), {"take": np.array(take), "x": x})
        for g, e in zip(got, jax.jit(fn)(np.array(take), x), strict=True):
            np.testing.assert_allclose(g, np.asarray(e), rtol=1e-6, atol=1e-7)


def test_converter_names_an_unsupported_primitive():
    def loop(x):
        return jax.lax.while_loop(lambda v: v < 10.0, lambda v: v * 2.0, x)

    with pytest.raises(UnsupportedPrimitive, match="while"):
        to_onnx(loop, [np.float32(1.0)], ["x"], ["y"])


def test_state_layout_names_new_fields_by_their_path():
    @struct.dataclass
    class Inner:
        slew: jax.Array

    @struct.dataclass
    class State:
        hzd: Inner
        substep: jax.Array

    tree = State(Inner(jnp.zeros(2)), jnp.zeros((), jnp.int32))
    assert layout.leaf_names(tree, "state") == ["state.hzd.slew", "state.substep"]


def test_controller_json_describes_every_tensor(exported):
    out, spec = exported
    assert sorted(p.name for p in out.iterdir()) == [
        "controller.json",
        "controller.onnx",
        "init.onnx",
        "observe.onnx",
        "policy.onnx",
    ]
    assert json.loads((out / "controller.json").read_text())["format"] == spec["format"]
    names = [r["name"] for r in spec["state"]]
    assert "state.latch.params.alpha" in names and "state.hzd.num_steps" in names
    inputs = [r["name"] for r in spec["controller"]["inputs"]]
    outputs = [r["name"] for r in spec["controller"]["outputs"]]
    assert inputs == names + [r["name"] for r in spec["observation"]]
    assert outputs == ["torque"] + ["next_" + n for n in names]
    assert all(r["units"] for r in spec["observation"])
    assert spec["timing"] == {**spec["timing"], "substep_s": 0.0005, "tick_substeps": 40}
    prov = spec["provenance"]
    assert prov["generation"] == 59 and prov["physics_steps"] == pytest.approx(944128000.0)
    assert set(spec["export"]["bytes"]) == {
        "controller.onnx",
        "init.onnx",
        "observe.onnx",
        "policy.onnx",
    }


def test_policy_graph_is_the_network(exported):
    out, spec = exported
    policy = load_inputs(RUN).policy
    x = np.linspace(-2.0, 2.0, 12, dtype=np.float32)
    y = _run(str(out / "policy.onnx"), {"x": x})[0]
    expected = policy.spec.network.apply(policy.spec.unravel(policy.params), x)
    # They agree to 1e-14 at JAX's default build; the tests' -O0 build (conftest) rounds
    # the sigmoid a few float32 ulps (3e-7) away from onnxruntime.
    np.testing.assert_allclose(y, np.asarray(expected), atol=1e-6)


def test_observe_graph_is_the_sensors_and_fall_test(exported):
    """observe.onnx against cassie.sensors and cassie.termination on perturbed states of the
    full model, upright and tipped over."""
    out, spec = exported
    sess = ort.InferenceSession(str(out / "observe.onnx"), providers=["CPUExecutionProvider"])
    term = load_inputs(RUN).policy.env.config.termination
    rng = np.random.default_rng(0)
    model = mujoco.MjModel.from_xml_path(str(deploy.ROOT / spec["observe"]["model"]))
    data = mujoco.MjData(model)
    sites = [model.site(n).id for n in spec["observe"]["sole_sites"]]
    for tilt in (0.05, 0.9, 2.5):
        mujoco.mj_resetDataKeyframe(model, data, 0)
        data.qpos[3:7] = [np.cos(tilt / 2), np.sin(tilt / 2), 0.3 * np.sin(tilt / 2), 0.0]
        data.qpos[3:7] /= np.linalg.norm(data.qpos[3:7])
        data.qvel[:] = rng.normal(0.0, 0.5, model.nv)
        mujoco.mj_forward(model, data)
        args = [np.float32(a) for a in (data.qpos, data.qvel, data.site_xpos[sites, 2])]
        cmd = np.float32([0.4, -0.1])
        got = sess.run(None, {"qpos": args[0], "qvel": args[1], "sole_z": args[2], "command": cmd})
        obs = sensors.hzd_observation(*args, cmd)
        expected = [*jax.tree.leaves(obs), termination.fell(args[0], obs.rpy, term)]
        for g, e in zip(got, expected, strict=True):
            np.testing.assert_allclose(g, np.asarray(e), rtol=1e-6, atol=1e-6)
        assert bool(got[-1]) == (tilt > 0.7)


@pytest.mark.timeout(300)
def test_onnx_controller_equals_jitted_controller_in_the_full_model(exported):
    """20 s of the full C MuJoCo model driven by the jitted controller under a schedule of
    four commands (about 60 stance switches), with the ONNX controller fed the same
    observation every substep and carrying its own state: equal switches, latches and
    counters at every substep, torques within TORQUE_ATOL_NM."""
    out, spec = exported
    engine = CMujocoEngine(load_inputs(RUN).policy)
    init_fn, step_fn = engine.policy.controller(engine.timestep_s)
    params = engine.policy.params

    def discrete(cs):  # every integer and bool leaf, whatever fields the state has
        return [x for x in jax.tree.leaves(cs) if not jnp.issubdtype(x.dtype, jnp.floating)]

    @jax.jit
    def control(cs, qpos, qvel, z, cmd):
        obs = sensors.hzd_observation(qpos, qvel, z, cmd)
        tau, cs = step_fn(params, cs, obs)
        return tau, cs, jax.tree.leaves(obs), jnp.stack([x.astype(jnp.int32) for x in discrete(cs)])

    onnx_ctrl = deploy.OnnxController(out, spec)
    obs_names = [r["name"] for r in spec["observation"]]
    int_names = [r["name"] for r in spec["state"] if r["dtype"] != "float32"]
    m, d = engine.model, mujoco.MjData(engine.model)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    mujoco.mj_forward(m, d)
    schedule = np.float32([(0.5, 0.0), (1.0, 0.0), (0.3, -0.3), (-0.5, 0.0)])
    n_sub = int(round(20.0 / engine.timestep_s))
    per_cmd = n_sub // len(schedule)
    z = d.site_xpos[engine.sole, 2]
    cs = jax.jit(init_fn)(sensors.hzd_observation(d.qpos, d.qvel, z, schedule[0]))
    for name, x in zip(
        obs_names,
        jax.tree.leaves(sensors.hzd_observation(d.qpos, d.qvel, z, schedule[0])),
        strict=True,
    ):
        np.copyto(onnx_ctrl.obs[name], np.asarray(x, np.float32))
    onnx_ctrl.reset()
    worst, stances = 0.0, set()
    for i in range(n_sub):
        tau, cs, obs, ints = control(
            cs, d.qpos, d.qvel, d.site_xpos[engine.sole, 2], schedule[i // per_cmd]
        )
        for name, x in zip(obs_names, obs, strict=True):
            np.copyto(onnx_ctrl.obs[name], x)
        tau_onnx = onnx_ctrl.step()
        tau, ints = np.asarray(tau), np.asarray(ints)
        worst = max(worst, float(np.max(np.abs(tau_onnx - tau))))
        got = [int(onnx_ctrl.state(n)) for n in int_names]
        assert got == ints.tolist(), f"substep {i}: {int_names} {got} vs {ints}"
        stances.add(got[int_names.index("state.hzd.stance")])
        d.ctrl[:] = tau / np.asarray(spec["motor_gear"])
        mujoco.mj_step(m, d)
    assert worst <= TORQUE_ATOL_NM, worst
    assert int(cs.hzd.num_steps) >= 50 and stances == {0, 1}
    assert d.qpos[2] > 0.7  # walked the schedule without a fall


@pytest.mark.timeout(300)
def test_deploy_walks_without_jax(exported, tmp_path):
    """hzd_mjx.deploy in a fresh interpreter: JAX never imported, two commands of the
    tracking grid walked without a fall within the tolerance, the error it reports is the
    evaluation's metric on its records, and the control step is timed."""
    out, spec = exported
    records = tmp_path / "records.npz"
    argv = [
        str(out),
        "--grid",
        "quick",
        "--seconds",
        "4",
        "--steady-from-s",
        "2",
        "--records",
        str(records),
    ]
    code = (
        "import sys; from hzd_mjx import deploy; rc = deploy.main(sys.argv[1:]); "
        "assert 'jax' not in sys.modules, sorted(m for m in sys.modules if 'jax' in m); "
        "sys.exit(rc)"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code, *argv], capture_output=True, text=True, timeout=280
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    assert summary["falls"] == 0 and summary["worst_error_mps"] <= 0.1
    lat = summary["latency"]
    assert 0 < lat["controller_cpu"]["median_us"] < lat["budget_us"]
    rec = dict(np.load(records))
    commands = np.repeat(rec.pop("commands")[:, None], rec["num_steps"].shape[1], axis=1)
    rows = tracking_errors(rec, commands, spec["timing"]["control_tick_s"], 2.0)
    for row, mine in zip(rows, summary["rows"], strict=True):
        np.testing.assert_allclose(mine["abs_error_mps"], row["abs_error_mps"], rtol=1e-6)


def test_export_and_deploy_refuse_bad_inputs(tmp_path, capsys):
    assert cli.main([str(tmp_path / "missing")]) == 2
    assert "missing does not exist" in capsys.readouterr().err
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    assert cli.main([str(RUN), "--params", str(bad)]) == 2
    assert "bad.npz is corrupt" in capsys.readouterr().err
    assert cli.main([str(RUN), "--substep-s", "0.0003", "--out", str(tmp_path)]) == 2
    assert "divide the control tick" in capsys.readouterr().err
    assert deploy.main([str(tmp_path)]) == 2
    assert "controller.json not found" in capsys.readouterr().err

"""The benchmark plots draw from results rows alone (no GPU, no timing)."""

from benchmarks import sweeps, train_sps


def _rows(memory):
    return [
        {
            "population": p,
            "ticks": 25,
            "raw_mjx_sps": 1e5 * p**0.5,
            "hzd_mjx_sps": 1.1e5 * p**0.5,
            "raw_physics_steps_per_s": 1e5 * p**0.5,
            "physics_steps_per_s": 1.1e5 * p**0.5,
            "peak_gpu_memory_bytes": memory and 2**20 * p // 16,
        }
        for p in (256, 1024, 4096)
    ]


def test_train_sps_plot_with_and_without_gpu_memory(tmp_path):
    for name, memory in (("gpu", True), ("cpu", None)):
        path = train_sps.plot_scaling(
            {"device": name, "rows": _rows(memory)}, tmp_path / f"{name}.png"
        )
        assert path.stat().st_size > 5000


def test_compare_plot_linear_and_log(tmp_path):
    for log_y in (False, True):
        path = tmp_path / f"sweep-{log_y}.png"
        assert sweeps.plot_sweep(_rows(True), "population", "P", "t", path, log_y) is None
        assert path.stat().st_size > 5000

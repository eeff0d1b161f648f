"""The GPU wheel set: the mujoco wheel slimmed without its GUI, pins as the project's."""

import tomllib
import zipfile
from pathlib import Path

import pytest

from benchmarks import gpu_wheels

pytestmark = pytest.mark.timeout(60)


def test_strip_wheel_drops_the_members_and_their_record_rows(tmp_path):
    src, dest = tmp_path / "m-1-py3-none-any.whl", tmp_path / "out.whl"
    record = (
        "mujoco/__init__.py,sha256=a,1\n"
        "mujoco/experimental/studio/app.so,sha256=b,2\n"
        "mujoco-1.dist-info/RECORD,,\n"
    )
    with zipfile.ZipFile(src, "w") as z:
        z.writestr("mujoco/__init__.py", "x = 1\n")
        z.writestr("mujoco/experimental/studio/app.so", b"\0" * 1000)
        z.writestr("mujoco-1.dist-info/RECORD", record)
    assert gpu_wheels.strip_wheel(src, dest) == 1
    with zipfile.ZipFile(dest) as z:
        assert z.testzip() is None
        assert z.namelist() == ["mujoco/__init__.py", "mujoco-1.dist-info/RECORD"]
        assert z.read("mujoco/__init__.py") == b"x = 1\n"
        rows = z.read("mujoco-1.dist-info/RECORD").decode().splitlines()
    assert rows == ["mujoco/__init__.py,sha256=a,1", "mujoco-1.dist-info/RECORD,,"]


def test_the_carried_pins_are_the_projects():
    meta = tomllib.loads((Path(gpu_wheels.ROOT) / "pyproject.toml").read_text())["project"]
    pins = meta["dependencies"] + meta["optional-dependencies"]["evosax"]
    for name in ("mujoco", "mujoco-mjx", "evosax"):
        ours = next(r for r in gpu_wheels.REQUIREMENTS if r.startswith(name + "=="))
        assert ours in pins
    # every requirement is carried (wheel names: lower case, "_" for "-")
    for r in gpu_wheels.REQUIREMENTS:
        assert r.split("==")[0].lower().replace("-", "_") + "-" in gpu_wheels.KEEP


def test_the_carried_size_counts_what_git_would_carry_and_the_wheels(tmp_path):
    """Tracked and untracked-but-not-ignored files count, ignored ones do not, except the
    carried .whl/; the campaign's status line names the total against the limit."""
    import subprocess

    from benchmarks import campaign

    repo = tmp_path / "repo"
    repo.mkdir()
    subprocess.run(["git", "init", "-q"], cwd=repo, check=True)
    (repo / ".gitignore").write_text(".whl/\nbuild/\n")  # 13 bytes
    (repo / "tracked.txt").write_bytes(b"x" * 100)
    subprocess.run(["git", "add", "."], cwd=repo, check=True)
    (repo / "new.txt").write_bytes(b"y" * 20)
    (repo / "build").mkdir()
    (repo / "build" / "big.bin").write_bytes(b"z" * 5000)
    (repo / ".whl").mkdir()
    (repo / ".whl" / "a.whl").write_bytes(b"w" * 300)
    assert gpu_wheels.carried_bytes(repo) == 13 + 100 + 20 + 300
    assert gpu_wheels.carried_bytes(repo, carry=()) == 133
    assert campaign.carry_line(repo).startswith("a GPU call carries 0.0 of 64 MiB")

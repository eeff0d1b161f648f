"""The README's controller example runs as written."""

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_controller_example_runs(capsys):
    text = README.read_text()
    section = text.split("## Using the controller in your own JAX code", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    exec(compile(code, "README example", "exec"), {})
    out = capsys.readouterr().out
    height = float(re.search(r"pelvis height ([0-9.]+) m", out).group(1))
    steps = int(re.search(r"after (\d+) steps", out).group(1))
    assert height > 0.8 and steps >= 2


def test_ci_runs_the_readme_test_command():
    ci = (README.parent / ".ci" / "run").read_text().strip().splitlines()[-1]
    assert ci in README.read_text()

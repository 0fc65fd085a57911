"""The README's quick start runs as printed."""

import json
import re
import subprocess
import sys
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def _section(title: str) -> str:
    text = README.read_text()
    start = text.index(f"## {title}")
    end = text.find("\n## ", start + 1)
    return text[start:end if end > 0 else None]


def test_quick_start_python_block_runs(tmp_path):
    code = re.search(r"```python\n(.*?)```", _section("Quick start (library)"), re.S).group(1)
    # the gradient against a central difference of the same function (measured: 1.3204e-3 against
    # 1.3184e-3 m per N m/rad); the exact CORA of the sets spans a range and peaks inside it (0.25-0.77, at K_p 48.7)
    code += (
        "\nassert s.peak_y.shape == (10_000,) and cora.shape == (10_000,)"
        "\npeak = lambda kp: float(je.simulate(p._replace(kp=kp), save='summary').peak_y)"
        "\nfd = (peak(51.0) - peak(49.0)) / 2"
        "\nassert float(g) > 0 and abs(float(g) - fd) < 0.01 * fd, (float(g), fd)"
        "\nassert 0 <= float(cora.min()) < float(cora.max()) - 0.3 and float(cora.max()) <= 1"
        "\nassert 20 < float(p.kp[int(jnp.argmax(cora))]) < 120\n")
    r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]


def test_quick_start_console_line_is_what_the_command_prints(tmp_path):
    block = re.search(r"```console\n\$ (jaxelbow .*?)\n(.*?)\n```", _section("Quick start (library)"), re.S)
    cmd, printed = block.group(1).split(), block.group(2)
    r = subprocess.run([sys.executable, "-m", "jaxelbow.cli", *cmd[1:]], cwd=tmp_path, capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    assert json.loads(r.stdout) == json.loads(printed)

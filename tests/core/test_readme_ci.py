"""README's two set-up commands are the ones .ci/run runs."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def readme_commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    section = text.split("## Install and test", 1)[1].split("\n## ", 1)[0]
    block = re.search(r"```[a-z]*\n(.*?)```", section, re.S)
    assert block, "no code block under ## Install and test"
    return [ln for ln in block.group(1).splitlines() if ln.strip()]


def test_readme_has_exactly_two_commands():
    cmds = readme_commands()
    assert len(cmds) == 2
    assert "pip install" in cmds[0]
    # torch comes from pyproject.toml's pin; the command may name it only pinned alike
    assert "torch" not in cmds[0] or "torch==2.13.0" in cmds[0]
    assert "pytest" in cmds[1]


def test_ci_reads_the_same_commands():
    script = (
        "source <(sed -n '/^mapfile/,/README.md)$/p' .ci/run); printf '%s\\n' \"${CMDS[@]}\""
    )
    out = subprocess.run(["bash", "-c", script], cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.splitlines() == readme_commands()


def test_torch_is_pinned():
    text = (ROOT / "pyproject.toml").read_text()
    assert '"torch==2.13.0"' in text

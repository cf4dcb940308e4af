"""`quadfield --version`: the installed package's version, from its metadata."""

import subprocess
import sys
import tomllib
from importlib.metadata import version
from pathlib import Path

PYPROJECT = Path(__file__).resolve().parents[2] / "pyproject.toml"


def test_version_prints_the_package_version_and_exits_0():
    exe = Path(sys.executable).with_name("quadfield")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "quadfield.cli"]
    proc = subprocess.run([*cmd, "--version"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    declared = tomllib.loads(PYPROJECT.read_text())["project"]["version"]
    assert proc.stdout == f"quadfield {declared}\n"
    assert declared == version("quadfield")
    assert proc.stderr == ""

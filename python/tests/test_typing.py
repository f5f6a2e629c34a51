"""`mypy --strict` passes on the examples and on a typed client
(test_typed_usage.py), against the package's own types (py.typed, _core.pyi)."""

import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def test_mypy_strict_passes_on_the_examples_and_a_typed_client():
    pytest.importorskip("mypy")
    targets = sorted(str(p) for p in (REPO / "examples").glob("*.py"))
    targets.append(str(Path(__file__).with_name("test_typed_usage.py")))
    out = subprocess.run(
        [sys.executable, "-m", "mypy", "--strict", "--no-incremental",
         "--config-file", str(REPO / "python" / "pyproject.toml"), *targets],
        capture_output=True, text=True, cwd=REPO / "python" / "tests")
    assert out.returncode == 0, out.stdout + out.stderr
    assert "Success" in out.stdout


def test_mypy_strict_catches_a_wrong_type(tmp_path):
    # The check can fail: a client passing a str where an index goes is refused.
    pytest.importorskip("mypy")
    bad = tmp_path / "bad.py"
    bad.write_text("import glance_rl\n\nglance_rl.decode_action('two')\n")
    out = subprocess.run([sys.executable, "-m", "mypy", "--strict", "--no-incremental",
                          "--config-file", str(REPO / "python" / "pyproject.toml"), str(bad)],
                         capture_output=True, text=True, cwd=tmp_path)
    assert out.returncode == 1 and "decode_action" in out.stdout, out.stdout

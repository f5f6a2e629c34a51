"""The package as users get it: its version, the abi3 wheel, the sdist built
and installed into a fresh virtual environment, and the `glance` command the
`cli` extra installs."""

import os
import re
import subprocess
import sys
import tarfile
import tomllib
import venv
import zipfile
from pathlib import Path

import pytest

import glance_rl

REPO = Path(__file__).resolve().parents[2]
VERSION = tomllib.loads((REPO / "Cargo.toml").read_text())["workspace"]["package"]["version"]
BIN = Path(sys.executable).parent


def test_version_is_the_crates_version():
    from importlib.metadata import version

    assert glance_rl.__version__ == VERSION == version("glance-rl")


def test_the_cli_extra_pins_the_cli_wheel_of_the_same_version():
    pyproject = tomllib.loads((REPO / "python" / "pyproject.toml").read_text())
    assert pyproject["project"]["optional-dependencies"]["cli"] == [f"glance-rl-cli=={VERSION}"]
    cli = tomllib.loads((REPO / "python-cli" / "pyproject.toml").read_text())
    assert cli["project"]["name"] == "glance-rl-cli" and cli["tool"]["maturin"]["bindings"] == "bin"


def glance_command():
    exe = BIN / "glance"
    if not exe.exists():
        if os.environ.get("GLANCE_REQUIRE_CLI") == "1":
            pytest.fail(f"no glance command in {BIN}: install ./python-cli (the cli extra)")
        pytest.skip("the glance command is not installed (pip install ./python-cli \"./python[cli]\")")
    return str(exe)


def test_the_pip_installed_glance_command_runs(tmp_path):
    glance = glance_command()
    out = subprocess.run([glance, "--version"], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == f"glance {VERSION}"
    maps = subprocess.run([glance, "maps"], capture_output=True, text=True, check=True).stdout
    for m in ["a", "b", "c", "d", "e"]:
        assert re.search(rf"^\s*{m}\b", maps, re.M), maps
    run = tmp_path / "run"
    subprocess.run([glance, "train", "--episodes", "5", "--steps", "20", "--seed", "2",
                    "--out", str(run), "-q"], check=True, capture_output=True, text=True)
    lines = (run / "metrics.csv").read_text().splitlines()
    assert len(lines) == 6 and lines[0].startswith("episode,")
    # The same run from Python gives the same rewards.
    r = glance_rl.train({"episodes": 5, "episode_steps": 20, "seed": 2})
    totals = [float(line.split(",")[3]) for line in lines[1:]]
    header = lines[0].split(",")
    assert header[3] == "total_reward"
    assert totals == pytest.approx(list(r.episodes["total_reward"]))


# --- building: slow (a build of the extension), run by scripts/test ---------------------------

needs_build = pytest.mark.skipif(
    os.environ.get("GLANCE_TEST_PACKAGING") != "1",
    reason="builds the wheel and the sdist: set GLANCE_TEST_PACKAGING=1 (scripts/test does)",
)


def build_env():
    """Builds reuse the workspace's target folder (its registry dependencies)
    and use the dev profile, as scripts/test does."""
    env = dict(os.environ)
    env.setdefault("CARGO_TARGET_DIR", str(REPO / "target"))
    env["MATURIN_PEP517_ARGS"] = "--profile " + os.environ.get("GLANCE_PY_PROFILE", "dev")
    return env


def fresh_venv(path: Path, interpreter: str | None = None) -> Path:
    if interpreter is None:
        venv.create(path, with_pip=True)
    else:
        subprocess.run([interpreter, "-m", "venv", str(path)], check=True)
    return path / "bin" / "python"


def other_pythons():
    """The oldest and newest CPython the wheel claims, where this machine has
    them (on the PATH, or installed by pyenv without being active)."""
    import glob
    import shutil

    found = []
    for name in ("python3.10", "python3.13"):
        candidates = [shutil.which(name)] + sorted(
            glob.glob(os.path.expanduser(f"~/.pyenv/versions/*/bin/{name}")))
        for c in candidates:
            if c and subprocess.run([c, "-c", "import venv, ensurepip"],
                                    capture_output=True).returncode == 0:
                found.append(c)
                break
    return found


SMOKE = """
import pickle, gymnasium as gym, glance_rl
assert glance_rl.__version__ == {version!r}
assert [m["name"] for m in glance_rl.maps()] == ["a", "b", "c", "d", "e"]
for env_id in ["glance/Drive-v0", "glance/Drive-e-traffic-v0"]:
    env = gym.make(env_id)
    env.reset(seed=1)
    env.step(0)
    pickle.loads(pickle.dumps(env)).step(1)
r = glance_rl.train({{"episodes": 3, "eval_episodes": 1}})
assert list(r.table2["rule"]) == ["1", "2", "3", "4–5"]
print("ok")
"""


def install_and_smoke(python: Path, target: Path):
    subprocess.run([str(python), "-m", "pip", "install", "--quiet", "--disable-pip-version-check",
                    str(target)], check=True, env=build_env(), cwd=python.parent)
    out = subprocess.run([str(python), "-c", SMOKE.format(version=VERSION)], capture_output=True,
                         text=True, cwd=python.parent.parent)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr[-3000:]


@needs_build
def test_the_sdist_holds_every_included_file_and_builds_in_a_fresh_venv(tmp_path):
    subprocess.run([sys.executable, "-m", "maturin", "sdist", "--out", str(tmp_path)],
                   check=True, cwd=REPO / "python", env=build_env(), capture_output=True)
    (sdist,) = tmp_path.glob("glance_rl-*.tar.gz")
    assert sdist.name == f"glance_rl-{VERSION}.tar.gz"
    with tarfile.open(sdist) as tar:
        names = {n.split("/", 1)[1] for n in tar.getnames() if "/" in n}
    # Everything the crates include at compile time (include_str!) is inside.
    for m in sorted((REPO / "maps").glob("*.toml")):
        assert f"crates/world/maps/{m.name}" in names, sorted(names)
    for r in sorted((REPO / "rules").glob("*.toml")):
        assert f"crates/core/rules/{r.name}" in names, sorted(names)
    # The extension builds from the core and vision, never the lab, reports or CLI.
    assert not any(n.startswith(("crates/cli/", "crates/report/", "crates/lab/")) for n in names)
    install_and_smoke(fresh_venv(tmp_path / "venv"), sdist)


@needs_build
def test_one_abi3_wheel_for_every_python_from_3_10(tmp_path):
    profile = os.environ.get("GLANCE_PY_PROFILE", "dev")
    subprocess.run([sys.executable, "-m", "maturin", "build", "--profile", profile, "--out",
                    str(tmp_path)], check=True, cwd=REPO / "python", env=build_env(),
                   capture_output=True)
    (wheel,) = tmp_path.glob("*.whl")
    assert re.fullmatch(rf"glance_rl-{re.escape(VERSION)}-cp310-abi3-\w+\.whl", wheel.name), wheel.name
    with zipfile.ZipFile(wheel) as z:
        files = set(z.namelist())
    assert {"glance_rl/py.typed", "glance_rl/_core.pyi", "glance_rl/__init__.py"} <= files
    assert any(re.fullmatch(r"glance_rl/_core\.abi3\.so", f) for f in files), sorted(files)
    install_and_smoke(fresh_venv(tmp_path / "venv"), wheel)
    # The same file on the other Pythons the machine has (3.10 needs tomli).
    for k, interpreter in enumerate(other_pythons()):
        install_and_smoke(fresh_venv(tmp_path / f"venv{k}", interpreter), wheel)

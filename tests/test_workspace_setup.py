"""The workspace builds from a clean tree, and the set-up script refuses a machine without its
prerequisites with a clear message (not a CMake trace)."""

import os
import pathlib
import shutil
import subprocess
import sys

import pytest

REPO = pathlib.Path(__file__).resolve().parents[1]
SETUP = REPO / "scripts" / "setup.sh"
VENV_BIN = REPO / ".venv" / "bin"


def _installed_by_a_clean_build():
    """True when ros2_ws/install is what scripts/setup.sh built into an empty build/ and
    install/ from the sources as they are now: its record of that build holds the hash of the
    sources now (scripts/sources_hash.sh: a file added, edited or deleted since changes it)."""
    clean = REPO / "ros2_ws" / "install" / ".clean_build.sha256"
    stamp = REPO / "ros2_ws" / "install" / ".sources.sha256"
    if not (clean.exists() and stamp.exists()):
        return False
    now = subprocess.run(["bash", str(REPO / "scripts" / "sources_hash.sh")], capture_output=True, text=True,
                         check=True, timeout=60).stdout.split()
    return clean.read_text().split()[:1] == stamp.read_text().split()[:1] == now


def test_workspace_builds_from_clean_tree(tmp_path):
    """colcon builds every package of the source tree into fresh build/install folders. When the
    workspace under test is itself such a build of these sources (a fresh clone's set-up, as in
    CI), its install space is checked instead of building the same sources a second time."""
    env = dict(os.environ)
    if _installed_by_a_clean_build():
        install = REPO / "ros2_ws" / "install"
    else:
        build, install = tmp_path / "build", tmp_path / "install"
        result = subprocess.run(
            [str(VENV_BIN / "colcon"), "--log-base", str(tmp_path / "log"), "build",
             "--base-paths", str(REPO / "ros2_ws" / "src"),
             "--build-base", str(build), "--install-base", str(install),
             "--event-handlers", "console_direct-",
             "--cmake-args", f"-DPython3_EXECUTABLE={VENV_BIN / 'python'}", "-DBUILD_TESTING=OFF"],
            cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
        assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    packages = sorted(p.name for p in install.iterdir() if p.is_dir())
    source_packages = sorted(p.name for p in (REPO / "ros2_ws" / "src").iterdir())
    assert packages == source_packages
    # The generated Python message module imports from that install space alone.
    check = subprocess.run(
        [sys.executable, "-c", "import foa_interfaces.msg as m; print(m.FoaMeasurement.__module__)"],
        env={**env, "PYTHONPATH": str(install / "foa_interfaces" / "lib" / "python3.11" / "site-packages"),
             "LD_LIBRARY_PATH": f"{install / 'foa_interfaces' / 'lib'}:{env.get('LD_LIBRARY_PATH', '')}"},
        capture_output=True, text=True, timeout=60)
    assert check.returncode == 0, check.stderr


def _bin_without(tmp_path, missing):
    """A PATH holding only the tools the script's first checks use, minus `missing`."""
    bindir = tmp_path / "bin"
    bindir.mkdir()
    base_python = pathlib.Path(sys.base_prefix) / "bin" / f"python{sys.version_info[0]}.{sys.version_info[1]}"
    tools = {"python3": str(base_python), "cmake": shutil.which("cmake"), "make": shutil.which("make"),
             "cc": shutil.which("cc"), "c++": shutil.which("c++")}
    for name in ("dirname", "head", "awk", "sha256sum", "cat", "grep", "sed", "rm", "touch", "mkdir"):
        tools[name] = shutil.which(name)
    for name, target in tools.items():
        if name != missing and target:
            (bindir / name).symlink_to(target)
    return str(bindir)


@pytest.mark.parametrize("missing,message", [
    ("cmake", "'cmake' not found"),
    ("make", "'make' not found"),
    ("cc", "no C compiler"),
    ("c++", "no C++ compiler"),
    ("python3", "python3 not found"),
])
def test_setup_refuses_missing_prerequisite(tmp_path, missing, message):
    path = _bin_without(tmp_path, missing)
    env = {"PATH": path, "HOME": str(tmp_path)}
    result = subprocess.run(["/bin/bash", str(SETUP)], env=env, capture_output=True, text=True, timeout=60)
    assert result.returncode != 0
    assert message in result.stderr, result.stderr
    assert "CMake Error" not in result.stderr


def _sources_newer_than_the_build():
    stamp = REPO / "ros2_ws" / "install" / ".sources.sha256"
    if not stamp.exists():
        return ["(no build stamp)"]
    built = stamp.stat().st_mtime
    newer = []
    for folder, _, files in os.walk(REPO / "ros2_ws" / "src", followlinks=True):
        if "__pycache__" not in folder:
            newer += [os.path.join(folder, f) for f in files if os.stat(os.path.join(folder, f)).st_mtime > built]
    return newer


def test_setup_rerun_does_nothing_already_done():
    # A rerun on stale sources would rebuild the install space under the tests running beside
    # this one: refuse instead.
    stale = _sources_newer_than_the_build()
    assert not stale, f"sources changed since the last setup (run scripts/setup.sh first): {stale[:3]}"
    result = subprocess.run(["/bin/bash", str(SETUP)], capture_output=True, text=True, timeout=600,
                            env={**os.environ})
    assert result.returncode == 0, result.stderr
    assert "venv packages up to date" in result.stdout
    assert "CMake path fix already applied" in result.stdout
    assert "workspace up to date" in result.stdout, result.stdout

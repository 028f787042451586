"""The README's examples run as written: every fenced block whose info string is
`bash runnable` is executed line by line (a trailing backslash continues a line), in one empty
temporary folder, in the order they appear, with DDS on loopback and the test's own domain;
each command must exit 0, or the code its line documents with a comment `# exit N`. Blocks
marked plain `bash` (long runs, placeholders like BAG_FOLDER, set-up) are not run."""

import os
import re
import subprocess
import time

import pytest

from conftest import REPO_ROOT, TEST_DOMAIN_ID

MARKER = "bash runnable"
BUDGET_S = 120          # per command


def runnable_commands(text):
    """[(line number, command, expected exit code)] of the README's runnable blocks."""
    commands, block, pending = [], None, None
    for number, line in enumerate(text.splitlines(), 1):
        fence = re.match(r"^```\s*(.*)$", line)
        if fence:
            block = None if block is not None else fence.group(1).strip()
            continue
        if block != MARKER:
            continue
        if pending is not None:
            start, so_far = pending
            line = so_far + " " + line.strip()
            number = start
        if line.rstrip().endswith("\\"):
            pending = (number, line.rstrip()[:-1])
            continue
        pending = None
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        code = re.search(r"#.*\bexit (\d+)\b", line)
        commands.append((number, line.strip(), int(code.group(1)) if code else 0))
    return commands


def test_readme_has_runnable_examples():
    commands = runnable_commands((REPO_ROOT / "README.md").read_text())
    assert len(commands) >= 5
    assert any(cmd.startswith("foa run") for _, cmd, _ in commands)


def test_readme_runnable_commands_run_as_written(tmp_path):
    commands = runnable_commands((REPO_ROOT / "README.md").read_text())
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(TEST_DOMAIN_ID))
    timings = []
    for number, command, expected in commands:
        start = time.monotonic()
        try:
            proc = subprocess.run(["bash", "-c", command], cwd=tmp_path, env=env, capture_output=True, text=True,
                                  timeout=BUDGET_S)
        except subprocess.TimeoutExpired:
            pytest.fail(f"README.md:{number}: `{command}` did not finish in {BUDGET_S} s")
        timings.append((time.monotonic() - start, command))
        assert proc.returncode == expected, (
            f"README.md:{number}: `{command}` exited {proc.returncode}, expected {expected}\n"
            f"{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}")
        assert "Traceback" not in proc.stderr, f"README.md:{number}: `{command}`\n{proc.stderr[-3000:]}"
    print("\n".join(f"{t:6.1f} s  {c}" for t, c in timings))

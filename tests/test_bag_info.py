"""`foa info BAG` (like `ros2 bag info`, plus the run config and seed), on a complete run bag,
its .mcap file and a killed recorder's bag; and the one-line verdict that ends `foa run` and
`foa replay` (exit 0 with estimates)."""

import signal
import subprocess
import time

import pytest
import yaml

from helpers import bag_messages


def _foa(*args, timeout=240):
    return subprocess.run(["foa", *args], capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("info") / "run"
    proc = _foa("run", "--steps", "24", "--seed", "3", "--out", str(out), "--no-progress", "--no-figures")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return out, proc


def test_run_ends_with_a_verdict(run):
    out, proc = run
    verdict = [line for line in proc.stdout.splitlines() if line.startswith("verdict:")]
    assert len(verdict) == 1 and proc.stdout.rstrip().endswith(verdict[0])
    metrics = yaml.safe_load((out / "metrics.yaml").read_text())["metrics"]
    assert verdict[0].startswith(f"verdict: {metrics['estimates']} estimates, first at "
                                 f"{metrics['first_estimate_time']:.1f} s (")
    assert "NO ESTIMATE" not in verdict[0]


def test_replay_ends_with_a_verdict(run, tmp_path):
    out, _ = run
    proc = _foa("replay", str(out / "bag"), "--out", str(tmp_path / "r"), "--no-progress")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    last = proc.stdout.rstrip().splitlines()[-1]
    assert last.startswith("verdict: ") and " estimates, first at " in last


@pytest.mark.parametrize("target", ["bag", "bag/bag.mcap"])
def test_info_lists_topics_types_counts_duration_config_and_seed(run, target):
    out, _ = run
    proc = _foa("info", str(out / target))
    assert proc.returncode == 0, proc.stderr
    text = proc.stdout
    messages = bag_messages(out / "bag")
    counts = {}
    for topic, _, _ in messages:
        counts[topic] = counts.get(topic, 0) + 1
    for topic, n in counts.items():
        line = next(line for line in text.splitlines() if f"Topic: {topic} " in line)
        assert line.rstrip().endswith(f"Count: {n}")
    assert f"Messages:          {len(messages)}" in text
    span = (max(t for _, t, _ in messages) - min(t for _, t, _ in messages)) * 1e-9
    assert f"Duration:          {span:.3f} s" in text
    assert "Seed:              3" in text
    assert "Run config:" in text and "seed: 3" in text
    assert "Type: foa_interfaces/msg/FoaMeasurement" in text


def test_info_on_a_killed_recorder_bag(tmp_path):
    run = tmp_path / "killed"
    proc = subprocess.Popen(["foa", "run", "--steps", "100000", "--seed", "9", "--out", str(run), "--no-progress",
                             "--no-figures", "--chunk-size", "8192"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    mcap_file = run / "bag" / "bag.mcap"
    deadline = time.monotonic() + 120
    while not (mcap_file.exists() and mcap_file.stat().st_size > 40_000):
        assert proc.poll() is None and time.monotonic() < deadline
        time.sleep(0.1)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    out = _foa("info", str(run / "bag"))
    assert out.returncode == 0, out.stderr
    assert "Seed:              9" in out.stdout and "/usv/acoustic/foa" in out.stdout

"""`foa info BAG` (like `ros2 bag info`, plus the run config and seed), on a complete run bag,
its .mcap file and a killed recorder's bag; and the one-line verdict that ends `foa run` and
`foa replay` (exit 0 with estimates). The complete run and the killed one are started together."""

import signal
import subprocess
import time
from concurrent.futures import ThreadPoolExecutor

import pytest
import yaml

from helpers import bag_messages


def _foa(*args, timeout=240):
    return subprocess.run(["foa", *args], capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Two runs started together (each in a DDS domain of its own): {"complete": (run folder,
    CompletedProcess)} of 24 steps, seed 3; {"killed": run folder}: seed 9, chunks of 8 KiB,
    SIGKILLed once its bag holds 40 kB."""
    base = tmp_path_factory.mktemp("info")
    out, killed = base / "run", base / "killed"
    long_run = subprocess.Popen(["foa", "run", "--steps", "100000", "--seed", "9", "--out", str(killed),
                                 "--no-progress", "--no-figures", "--chunk-size", "8192"], stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        with ThreadPoolExecutor(1) as pool:
            complete = pool.submit(_foa, "run", "--steps", "24", "--seed", "3", "--out", str(out), "--no-progress",
                                   "--no-figures")
            mcap_file = killed / "bag" / "bag.mcap"
            deadline = time.monotonic() + 120
            while not (mcap_file.exists() and mcap_file.stat().st_size > 40_000):
                assert long_run.poll() is None and time.monotonic() < deadline
                time.sleep(0.1)
            long_run.send_signal(signal.SIGKILL)
            long_run.wait(timeout=30)
            proc = complete.result()
    finally:
        if long_run.poll() is None:
            long_run.kill()
            long_run.wait()
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return {"complete": (out, proc), "killed": killed}


@pytest.fixture(scope="module")
def run(runs):
    return runs["complete"]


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


def test_a_run_folder_stands_for_its_bag_and_a_folder_without_one_says_so(run, tmp_path):
    """`foa info RUN` and `foa metrics RUN` read RUN/bag (they used to say the bag "could not
    be read past message 0", which reads like damage); a folder holding no bag gets an error
    that says what it is, exit 2; `foa metrics` prints YAML, the values of metrics.yaml."""
    out, _ = run
    assert _foa("info", str(out)).stdout == _foa("info", str(out / "bag")).stdout
    printed = _foa("metrics", str(out))
    assert printed.returncode == 0, printed.stderr
    shown = yaml.safe_load(printed.stdout)
    recorded = yaml.safe_load((out / "metrics.yaml").read_text())["metrics"]
    assert shown["seed"] == 3 and shown["diverged"] is recorded["diverged"]
    for key in ("estimates", "rmse_position", "nees6_bounds", "divergence_reason"):
        assert shown[key] == recorded[key], key
    (tmp_path / "empty").mkdir()
    for command in ("info", "metrics", "replay"):
        proc = _foa(command, str(tmp_path / "empty"), *(["--out", str(tmp_path / "r")] if command == "replay" else []))
        assert proc.returncode == 2, (command, proc.stdout, proc.stderr)
        assert "is a folder without a rosbag2 bag in it" in proc.stderr, (command, proc.stderr)
    assert not (tmp_path / "r").exists()


def test_plot_of_a_damaged_run_bag_is_one_line(run, tmp_path):
    """foa plot on a run whose bag is cut short: one line and exit 2 (it was a traceback)."""
    out, _ = run
    data = (out / "bag" / "bag.mcap").read_bytes()
    (tmp_path / "cut" / "bag").mkdir(parents=True)
    (tmp_path / "cut" / "bag" / "bag.mcap").write_bytes(data[: int(len(data) * 0.8)])
    proc = _foa("plot", str(tmp_path / "cut"))
    assert proc.returncode == 2 and proc.stderr.startswith("foa plot: ") and "Traceback" not in proc.stderr, proc.stderr
    assert "foa repair" in proc.stderr


def test_replay_says_which_bag_parameters_it_overrode_and_warns_without_depth(run, tmp_path):
    """The bag's estimator parameters a -p overrides are listed as overridden (the console used to
    list the bag's value as the one used); a remap of a topic the estimator does not have, and a
    bag without depth reports, get a warning (both used to pass in silence)."""
    import dataclasses

    import foreign_bags as fb

    out, _ = run
    proc = _foa("replay", str(out / "bag"), "--out", str(tmp_path / "r"), "--no-progress", "-p", "estimator.window_size=10",
                "-r", "/usv/imu:=/usv/gps/vel")
    assert proc.returncode == 0, proc.stderr
    assert "-r /usv/imu:=/usv/gps/vel: the estimator has no topic /usv/imu" in proc.stderr, proc.stderr
    lines = proc.stdout.splitlines()
    assert "overridden by -p / --params-file: window_size=10" in proc.stdout, proc.stdout
    assert not any(line.startswith("estimator parameters from the bag") and "window_size" in line for line in lines)
    assert "no depth report" not in proc.stderr
    data = fb.generate(fb.ForeignScenario(geometry="weave", seed=5, n_pings=40))
    fb.write_bag(tmp_path / "nodepth", dataclasses.replace(data, depth=[]))
    proc = _foa("replay", str(tmp_path / "nodepth"), "--out", str(tmp_path / "r2"), "--no-progress",
                "-p", f"estimator.datum=[{','.join(map(str, data.scenario.datum))}]")
    assert proc.returncode in (0, 3), proc.stderr
    assert "warning: no depth report on /usv/acoustic/depth" in proc.stderr, proc.stderr


def test_info_on_a_killed_recorder_bag(runs):
    run = runs["killed"]
    assert not (run / "bag" / "metadata.yaml").exists()     # killed: never finalised
    out = _foa("info", str(run / "bag"))
    assert out.returncode == 0, out.stderr
    assert "Seed:              9" in out.stdout and "/usv/acoustic/foa" in out.stdout


def test_reading_chosen_topics_reads_those_only(run):
    """read_messages / RecordedMessages with a topic list: only those topics; none of them in
    the bag gives nothing (rosbags takes an empty connection list for all of them: a run with
    no estimate once read its /clock messages as estimates)."""
    from foa_bringup.bags import RecordedMessages, read_messages

    out, _ = run
    assert list(read_messages(out / "bag", ["/no/such/topic"])) == []
    assert list(RecordedMessages(out / "bag", ["/no/such/topic"])) == []
    estimates = [m.topic for m in read_messages(out / "bag", ["/auv/estimate"])]
    assert estimates and set(estimates) == {"/auv/estimate"}
    recorded = list(RecordedMessages(out / "bag"))
    assert len(recorded) == len(bag_messages(out / "bag")) and all(hasattr(obj, "__dataclass_fields__")
                                                                    for _, _, obj in recorded[:5])

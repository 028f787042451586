"""`foa run` end to end: a short closed-loop run in one process and as separate OS processes
record the same bag; the bag reopens with rosbags and with mcap-ros2-support, holds the config
and seed, lost nothing; metrics and figures are written; Ctrl-C leaves a complete, readable
bag; without foa_analysis installed `foa run` still runs and records. (Bad input, `foa run`'s
among it: tests/test_bad_input.py.) Runs that do not depend on each other are started together:
each joins a DDS domain of its own (tests/test_isolation.py holds that two runs started
together record what each records alone)."""

import os
import re
import signal
import subprocess
import sys
import time

import pytest
import yaml

from helpers import bag_messages, canonical_messages, run_concurrently

STEPS = 16


def _foa(*args, timeout=240):
    return subprocess.run(["foa", *args], capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("runs")
    inproc, procs = run_concurrently([
        ["foa", "run", "--steps", str(STEPS), "--seed", "4", "--out", str(base / "inproc"), "--no-progress"],
        ["foa", "run", "--steps", str(STEPS), "--seed", "4", "--out", str(base / "procs"), "--no-progress",
         "--processes", "--no-figures"]])
    assert inproc.returncode == 0, inproc.stdout + inproc.stderr
    assert procs.returncode == 0, procs.stdout + procs.stderr
    return base, inproc, procs


def test_in_process_and_processes_record_the_same_bag(runs):
    """The same bag, and the same node counters in metrics.yaml: with --processes each node
    process leaves its counts when it ends (foa_common.node_main; they used to be missing)."""
    base, _, _ = runs
    a = canonical_messages(bag_messages(base / "inproc" / "bag"))
    b = canonical_messages(bag_messages(base / "procs" / "bag"))
    assert len(a) > 10 * STEPS
    assert a == b
    counted = [yaml.safe_load((base / run / "metrics.yaml").read_text())["node_counters"] for run in ("inproc", "procs")]
    assert set(counted[0]) >= {"usv_sim", "estimator", "planner"} and counted[0] == counted[1], counted


def test_run_folder_and_summary(runs):
    base, inproc, _ = runs
    run = base / "inproc"
    for name in ("config.yaml", "metrics.yaml", "figures/plan_view.png", "figures/errors.png",
                 "figures/planner_costs.png", "bag/metadata.yaml", "bag/bag.mcap"):
        assert (run / name).exists(), name
    out = inproc.stdout
    for label in ("position RMSE", "velocity RMSE", "USV MAS / MATR", "mean NEES", "steps", "real-time factor"):
        assert label in out, out
    # --steps N: N steps after tick 0 (the lockstep's N + 1 ticks, as metrics.yaml counts them).
    assert re.search(rf"^\s*steps\s+{STEPS}$", out, re.M), out
    result = yaml.safe_load((run / "metrics.yaml").read_text())
    assert result["recording"]["lost"] == {}
    assert result["steps"] == STEPS + 1
    # Every topic of the contract is in the bag, /clock once per step.
    counts = result["recording"]["recorded"]
    for topic in ("/usv/acoustic/foa", "/usv/acoustic/depth", "/usv/gps/fix", "/usv/gps/vel", "/usv/cmd_vel",
                  "/auv/estimate", "/planner/status", "/sim/auv/ground_truth", "/sim/usv/ground_truth", "/clock"):
        assert topic in counts, topic
    assert counts["/clock"] == STEPS + 1
    assert counts["/usv/cmd_vel"] == STEPS + 1


def test_metrics_come_from_the_bag_and_count_the_whole_estimator(runs):
    """metrics.yaml's figures are those of the recorded bag (the post-run analysis reads the
    bag back instead of holding every message of the run in memory), and its node counters
    hold the estimator's whole count, tracker and GPS association included (as /diagnostics
    does): FOAs dropped for want of GPS must show there, not only on /diagnostics."""
    from foa_analysis import metrics, tables

    base, _, _ = runs
    run = base / "inproc"
    result = yaml.safe_load((run / "metrics.yaml").read_text())
    cfg = yaml.safe_load((run / "config.yaml").read_text())["config"]
    from_bag = metrics.run_metrics(tables.from_bag(run / "bag"), cfg["run"]["divergence_error"]).as_dict()
    assert result["metrics"]["estimates"] == from_bag["estimates"] > 0
    assert result["metrics"]["rmse_position"] == pytest.approx(from_bag["rmse_position"], rel=1e-12)
    estimator = result["node_counters"]["estimator"]
    assert estimator.get("initialised", 0) >= 1 and estimator.get("init_batch_done", 0) >= 1, estimator


def test_bag_reopens_with_rosbags_and_mcap_ros2_and_holds_config_and_seed(runs):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader

    from foa_bringup.bags import typestore

    bag = runs[0] / "inproc" / "bag"
    with AnyReader([bag], default_typestore=typestore()) as reader:
        n_rosbags = sum(1 for _ in reader.messages())
        info = {c.topic: c.msgcount for c in reader.connections}
    with open(bag / "bag.mcap", "rb") as fh:
        decoded = list(make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages())
    assert n_rosbags == len(decoded) == sum(info.values())
    foa = [ros_msg for _, channel, _, ros_msg in decoded if channel.topic == "/usv/acoustic/foa"]
    assert foa and all(9000 < m.frequency < 11000 for m in foa)
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["storage_identifier"] == "mcap" and meta["message_count"] == n_rosbags
    assert meta["custom_data"]["seed"] == "4"
    assert yaml.safe_load(meta["custom_data"]["foa_run_config"])["run"]["seed"] == 4
    with open(bag / "bag.mcap", "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        assert summary.chunk_indexes, "the bag must be chunked"
        records = {m.name: m.metadata for m in reader.iter_metadata()}
    assert records["foa_run"]["seed"] == "4"
    # Chunk CRCs are written (and checked on a validating read).
    from mcap.stream_reader import StreamReader
    from mcap.records import Chunk

    with open(bag / "bag.mcap", "rb") as fh:
        chunks = [r for r in StreamReader(fh, validate_crcs=True, emit_chunks=True).records if isinstance(r, Chunk)]
    assert chunks and all(c.uncompressed_crc != 0 for c in chunks)


def test_metrics_command_on_the_bag_equals_the_run(runs):
    run = runs[0] / "inproc"
    out = _foa("metrics", str(run / "bag"), "--json")
    assert out.returncode == 0, out.stderr
    import json

    from_bag = json.loads(out.stdout)
    from_run = yaml.safe_load((run / "metrics.yaml").read_text())["metrics"]
    for key in ("rmse_position", "rmse_velocity", "usv_mas", "usv_matr", "mean_nees6", "estimates"):
        assert from_bag[key] == pytest.approx(from_run[key], rel=1e-12), key


def test_plot_redraws_run_figures(runs):
    run = runs[0] / "procs"
    out = _foa("plot", str(run))
    assert out.returncode == 0, out.stderr
    assert (run / "figures" / "plan_view.png").stat().st_size > 10_000


def test_run_without_foa_analysis_runs_and_records(tmp_path):
    """foa_bringup alone (foa_analysis off the path): the run, its bag, config and recording
    check, no metrics or figures, and none of the analysis subcommands; a --duration that is not
    a whole number of steps is rounded to whole steps, with a note."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        p for p in os.environ["PYTHONPATH"].split(os.pathsep) if f"{os.sep}foa_analysis{os.sep}" not in p))
    # (from tmp_path: in the repository root its source folder would import as a namespace package)
    probe = subprocess.run([sys.executable, "-c", "import foa_analysis"], env=env, cwd=tmp_path, capture_output=True)
    assert probe.returncode != 0, "foa_analysis is still importable"
    run = tmp_path / "r"
    # (--duration 25 s at T0 = 3 s: 8 whole steps, 24 s, and a note that says so)
    out = subprocess.run([sys.executable, "-m", "foa_bringup.cli", "run", "--duration", "25", "--seed", "4", "--out",
                          str(run), "--no-progress"], env=env, cwd=tmp_path, capture_output=True, text=True,
                         timeout=240)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "duration 25 s is not a whole number of 3-s steps: running 8 steps, 24 s" in out.stderr, out.stderr
    assert re.search(r"^\s*steps\s+8$", out.stdout, re.M) and "estimates / first at" in out.stdout, out.stdout
    assert "verdict: " in out.stdout and "RMSE" not in out.stdout
    result = yaml.safe_load((run / "metrics.yaml").read_text())
    assert list(result) == ["steps", "sim_time", "wall_time", "real_time_factor", "interrupted", "recording",
                            "node_counters"]
    assert result["steps"] == 9 and result["recording"]["lost"] == {}
    assert (run / "config.yaml").exists() and (run / "bag" / "bag.mcap").exists() and not (run / "figures").exists()
    usage = subprocess.run([sys.executable, "-m", "foa_bringup.cli", "--help"], env=env, cwd=tmp_path,
                           capture_output=True, text=True, timeout=60)
    assert "{run,replay,info,repair}" in usage.stdout, usage.stdout


SIGNALS = (signal.SIGINT, signal.SIGTERM)


@pytest.fixture(scope="module")
def interrupted(tmp_path_factory):
    """{signal: (run folder, exit code, output)}: one long run per signal, started together,
    each sent its signal a second after its bag has begun."""
    base = tmp_path_factory.mktemp("interrupted")
    started = {}
    for sig in SIGNALS:
        run = base / sig.name
        started[sig] = run, subprocess.Popen(["foa", "run", "--steps", "5000", "--out", str(run), "--no-progress",
                                              "--no-figures"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                             text=True)
    try:
        deadline = time.monotonic() + 60
        for run, proc in started.values():
            while not ((run / "bag" / "bag.mcap").exists() and (run / "bag" / "bag.mcap").stat().st_size > 1000):
                assert proc.poll() is None, proc.communicate()[0]
                assert time.monotonic() < deadline, "the run never started writing its bag"
                time.sleep(0.2)
        time.sleep(1.0)
        for sig, (_, proc) in started.items():
            proc.send_signal(sig)
        outputs = {sig: proc.communicate(timeout=60)[0] for sig, (_, proc) in started.items()}
        return {sig: (run, proc.returncode, outputs[sig]) for sig, (run, proc) in started.items()}
    finally:
        for _, proc in started.values():
            if proc.poll() is None:
                proc.kill()
                proc.communicate()


@pytest.mark.parametrize("sig", SIGNALS)
def test_ctrl_c_stops_cleanly_with_a_readable_bag(interrupted, sig):
    run, returncode, out = interrupted[sig]
    assert returncode == 130, out
    assert "interrupted" in out
    messages = bag_messages(run / "bag")      # a complete bag: index and summary present
    assert len(messages) > 20
    result = yaml.safe_load((run / "metrics.yaml").read_text())
    assert result["interrupted"] is True and result["recording"]["lost"] == {}


def test_ctrl_c_after_recording_keeps_the_run_folder(tmp_path):
    """A Ctrl-C that lands after the bag is closed, while the metrics and figures are made,
    stops the command but keeps the run folder and its complete bag (it used to remove the
    folder it had created, bag and all). The signal is sent as soon as the bag's metadata.yaml
    (written when the bag closes) appears; if the analysis is over by then, the run ends
    normally: either way the recording must be there."""
    run = tmp_path / "r"
    proc = subprocess.Popen(["foa", "run", "--steps", "200", "--out", str(run), "--no-progress"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 180
        while not (run / "bag" / "metadata.yaml").exists():
            assert proc.poll() is None, proc.communicate()[0]
            assert time.monotonic() < deadline, "the run never closed its bag"
            time.sleep(0.01)
        proc.send_signal(signal.SIGINT)
        out = proc.communicate(timeout=60)[0]
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode in (0, 130), out
    assert len(bag_messages(run / "bag")) > 200, out
    assert (run / "config.yaml").exists(), out


def test_replaying_the_run_bag_reproduces_its_estimates(runs, tmp_path):
    """`foa replay` of a run's bag (with the estimator parameters the bag carries) gives the
    very estimates the closed loop published."""
    run = runs[0] / "inproc"
    out = _foa("replay", str(run / "bag"), "--out", str(tmp_path / "replay"), "--no-progress")
    assert out.returncode == 0, out.stdout + out.stderr
    assert "estimator parameters from the bag's run config" in out.stdout
    original = [(t, m) for topic, t, m in bag_messages(run / "bag") if topic == "/auv/estimate"]
    replayed = [(t, m) for topic, t, m in bag_messages(tmp_path / "replay" / "estimates") if topic == "/auv/estimate"]
    assert len(original) == len(replayed) > 0
    for (ta, a), (tb, b) in zip(original, replayed):
        assert ta == tb
        assert (a.position.x, a.position.y, a.position.z, a.velocity.x) == (b.position.x, b.position.y, b.position.z,
                                                                             b.velocity.x)
        assert list(a.covariance) == list(b.covariance)
    # The replay scored against the run's truth (`foa metrics REPLAY --truth RUN`): the run's
    # own metrics, since the estimates are the same; without --truth the replay has no truth.
    scored = _foa("metrics", str(tmp_path / "replay"), "--truth", str(run), "--json")
    assert scored.returncode == 0, scored.stderr
    from_run = yaml.safe_load((run / "metrics.yaml").read_text())["metrics"]
    scored = yaml.safe_load(scored.stdout)
    for key in ("estimates", "rmse_position", "rmse_velocity", "mean_nees6", "usv_mas", "diverged"):
        assert scored[key] == pytest.approx(from_run[key], rel=1e-9), key
    bare = _foa("metrics", str(tmp_path / "replay"))
    assert bare.returncode == 2 and "--truth" in bare.stderr, bare.stderr
    # A replay records the seed of the bag it replayed: a truth of another seed is refused.
    meta = tmp_path / "replay" / "estimates" / "metadata.yaml"
    assert "replayed_seed: '4'" in meta.read_text()
    meta.write_text(meta.read_text().replace("replayed_seed: '4'", "replayed_seed: '5'"))
    other = _foa("metrics", str(tmp_path / "replay"), "--truth", str(run))
    assert other.returncode == 2 and "seed 5" in other.stderr and "seed 4" in other.stderr, other.stderr
    # ... and one of another config (case, mode, settings) of the same seed.
    text = meta.read_text().replace("replayed_seed: '5'", "replayed_seed: '4'")
    digest = re.search(r"replayed_config: '?([0-9a-f]{16})", text).group(1)
    meta.write_text(text.replace(digest, "f" * 16))
    other = _foa("metrics", str(tmp_path / "replay"), "--truth", str(run))
    assert other.returncode == 2 and "another config" in other.stderr, other.stderr


def test_metrics_take_the_run_configs_divergence_limit():
    from foa_analysis.commands import run_divergence_limit

    from foa_bringup import runconfig

    cfg = runconfig.apply_overrides(runconfig.load(), ["run.divergence_error=2.5"])
    assert run_divergence_limit({"foa_run_config": runconfig.to_yaml(cfg)}) == 2.5
    assert run_divergence_limit({}) == 50.0 and run_divergence_limit({"foa_run_config": "not: [yaml"}) == 50.0

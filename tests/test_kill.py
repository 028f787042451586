"""Nothing lost on kill: a SIGKILLed `foa run` leaves its config, seed and settings (config.yaml
and the bag's MCAP metadata record, written before tick 0), so its repaired bag replays with
the run's estimator parameters; the node processes of a SIGKILLed `foa run --processes` die
with it; a bag with one damaged chunk keeps every intact chunk after it (repair and replay);
`foa repair` refuses a file that is not MCAP; `foa replay RUN/bag/bag.mcap` = `foa replay RUN/bag`.
The module's runs are started together (each in a DDS domain of its own), and so are the two
replays compared."""

import os
import shutil
import signal
import struct
import subprocess
import time

import pytest
import yaml

from helpers import bag_messages, run_concurrently

CHUNK = 8 * 1024


def _foa(*args, timeout=240):
    return subprocess.run(["foa", *args], capture_output=True, text=True, timeout=timeout)


def _start_run(out, *extra):
    return subprocess.Popen(["foa", "run", "--steps", "100000", "--out", str(out), "--no-progress", "--no-figures",
                             "--chunk-size", str(CHUNK), *extra],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)


def _wait_for_bag(proc, run, size, timeout_s=120):
    mcap_file = run / "bag" / "bag.mcap"
    deadline = time.monotonic() + timeout_s
    while not (mcap_file.exists() and mcap_file.stat().st_size > size):
        assert proc.poll() is None, "the run ended before it could be killed"
        assert time.monotonic() < deadline, "the bag never grew"
        time.sleep(0.1)


def _chunks(path):
    """(offset, length) of the chunk records of a complete MCAP file."""
    data = path.read_bytes()
    off, out = 8, []
    while off + 9 <= len(data):
        op, length = data[off], struct.unpack_from("<Q", data, off + 1)[0]
        if op == 0x06:
            out.append((off, length))
        if op == 0x0F:
            break
        off += 9 + length
    return out


def _children(pid):
    out = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as fh:
                    fields = fh.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                out.append(int(entry))
    return out


def _alive(pid):
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The module's three runs, started together (each in a DDS domain of its own):
    "complete": a complete run of 60 steps, seed 5; and two long runs SIGKILLed once their bags
    have grown: "in_process" (seed 7, at 12 chunks) and "processes" (--processes, at 2 chunks).
    {name: run folder}, and for "processes" also its node processes before the kill
    ("children") and those alive 20 s after it ("orphans")."""
    base = tmp_path_factory.mktemp("kill")
    complete = subprocess.Popen(["foa", "run", "--steps", "60", "--seed", "5", "--out", str(base / "run"),
                                 "--no-progress", "--no-figures", "--chunk-size", str(CHUNK)],
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    runs = {"in_process": (base / "in_process", 12, ("--seed", "7")),
            "processes": (base / "processes", 2, ("--processes",))}
    procs = {name: _start_run(run, *extra) for name, (run, _, extra) in runs.items()}
    children = []
    try:
        out = {}
        for name, (run, chunks, _) in runs.items():
            _wait_for_bag(procs[name], run, chunks * CHUNK)
            if name == "processes":
                children = _children(procs[name].pid)
            procs[name].send_signal(signal.SIGKILL)
            procs[name].wait(timeout=30)
            out[name] = run
        deadline = time.monotonic() + 20
        while any(_alive(c) for c in children) and time.monotonic() < deadline:
            time.sleep(0.1)
        out["children"] = children
        out["orphans"] = [c for c in children if _alive(c)]
        output = complete.communicate(timeout=240)[0]
        assert complete.returncode in (0, 3), output
        out["complete"] = base / "run"
        return out
    finally:
        for proc in [complete, *procs.values()]:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        for c in children:
            if _alive(c):
                os.kill(c, signal.SIGKILL)


@pytest.fixture(scope="module")
def complete_run(runs):
    return runs["complete"]


def test_killed_run_keeps_config_seed_and_replays_with_the_run_parameters(runs, tmp_path):
    from foa_bringup.bags import bag_custom_data

    run = runs["in_process"]
    assert not (run / "bag" / "metadata.yaml").exists()          # killed: never finalised
    saved = yaml.safe_load((run / "config.yaml").read_text())
    assert saved["config"]["run"]["seed"] == 7 and "estimator" in saved["node_parameters"]
    custom = bag_custom_data(run / "bag")                          # from the MCAP metadata record
    assert custom["seed"] == "7" and yaml.safe_load(custom["foa_run_config"])["run"]["seed"] == 7

    repaired = tmp_path / "repaired"
    out = _foa("repair", str(run / "bag"), "--out", str(repaired))
    assert out.returncode == 0, out.stdout + out.stderr
    meta = yaml.safe_load((repaired / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["custom_data"]["seed"] == "7"
    replayed = _foa("replay", str(repaired), "--out", str(tmp_path / "replay"), "--no-progress")
    assert "estimator parameters from the bag's run config" in replayed.stdout, replayed.stdout + replayed.stderr
    assert replayed.returncode == 0, replayed.stdout + replayed.stderr      # estimates made
    assert "verdict:" in replayed.stdout


def test_processes_die_with_their_killed_parent(runs):
    assert len(runs["children"]) == 5, runs["children"]
    assert not runs["orphans"], "orphan node processes survived their parent"


@pytest.mark.parametrize("where", ["payload", "length"])
def test_damaged_chunk_keeps_every_intact_chunk_after_it(complete_run, tmp_path, where):
    from foa_bringup.bags import scan_mcap
    from foa_bringup.replay import replay

    bag = tmp_path / "damaged"
    shutil.copytree(complete_run / "bag", bag)
    mcap_file = bag / "bag.mcap"
    chunks = _chunks(mcap_file)
    assert len(chunks) >= 6
    off, length = chunks[len(chunks) // 3]
    data = bytearray(mcap_file.read_bytes())
    if where == "payload":
        data[off + length - 100] ^= 0xFF                     # a bit flip inside the chunk
    else:
        data[off + 1:off + 9] = struct.pack("<Q", 1 << 40)    # its length: the scan must find the next chunk
    mcap_file.write_bytes(bytes(data))
    (bag / "metadata.yaml").unlink()

    intact = scan_mcap(complete_run / "bag" / "bag.mcap")
    total = len(intact.messages)
    damaged = scan_mcap(mcap_file)
    assert len(damaged.damaged) == 1 and damaged.chunks_ok == len(chunks) - 1
    lost = total - len(damaged.messages)
    assert 0 < lost < total / 5                              # one chunk's worth, not everything after it
    last_kept = max(t for _, t, _ in damaged.messages)
    assert last_kept == max(t for _, t, _ in intact.messages)   # the chunks after the damage are there

    out = _foa("repair", str(bag), "--out", str(tmp_path / "fixed"))
    assert out.returncode == 0, out.stdout + out.stderr
    assert "1 damaged" in out.stdout
    assert len(bag_messages(tmp_path / "fixed")) == len(damaged.messages) - damaged.orphans()

    result = replay(bag, tmp_path / "replay", progress=False)
    assert "damaged" in result.read_error
    foa_total = sum(1 for topic, _, _ in bag_messages(complete_run / "bag") if topic == "/usv/acoustic/foa")
    played = result.messages_played["/usv/acoustic/foa"]
    assert foa_total * 0.75 < played < foa_total


def test_repair_refuses_what_is_not_mcap(tmp_path):
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(os.urandom(10_000))
    out = _foa("repair", str(junk), "--out", str(tmp_path / "fixed"))
    assert out.returncode == 2 and "not an MCAP file" in out.stderr and "Traceback" not in out.stderr
    assert not (tmp_path / "fixed").exists()


def test_replay_of_the_mcap_file_equals_replay_of_the_folder(complete_run, tmp_path):
    a, b = run_concurrently([
        ["foa", "replay", str(complete_run / "bag"), "--out", str(tmp_path / "a"), "--no-progress"],
        ["foa", "replay", str(complete_run / "bag" / "bag.mcap"), "--out", str(tmp_path / "b"), "--no-progress"]])
    assert a.returncode == b.returncode and a.returncode in (0, 3), a.stdout + a.stderr + b.stdout + b.stderr
    assert "estimator parameters from the bag's run config" in b.stdout
    assert (tmp_path / "a" / "estimates.csv").read_text() == (tmp_path / "b" / "estimates.csv").read_text()
    assert a.stdout.splitlines()[-1] == b.stdout.splitlines()[-1]      # the same verdict

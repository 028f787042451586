"""A bag whose recorder was killed (SIGKILL mid-run: no summary, a torn last chunk) is
repaired into a complete bag holding every message of every complete chunk: at most the last
chunk is lost, and what is kept is exactly the start of the uninterrupted run's bag."""

import signal
import subprocess
import time

import pytest
from mcap.exceptions import McapError
from mcap.records import Message
from mcap.stream_reader import StreamReader

from helpers import bag_messages, canonical_messages

CHUNK = 32 * 1024


def _complete_chunk_messages(path):
    """Messages inside the CRC-valid complete chunks of a (damaged) MCAP file, counted by the
    mcap library's own record parser (it unpacks each chunk whole, checking its CRC)."""
    count = chunks = 0
    with open(path, "rb") as fh:
        try:
            for record in StreamReader(fh, validate_crcs=True).records:
                if isinstance(record, Message):
                    count += 1
        except (McapError, EOFError, ValueError):
            pass      # the torn chunk at the end
    return count


@pytest.fixture
def uninterrupted(tmp_path):
    """The uninterrupted reference run, started at once so that it goes beside the run that is
    killed (each in a DDS domain of its own): (process, run folder, log file)."""
    run, log = tmp_path / "full", tmp_path / "full.log"
    with open(log, "w") as fh:
        # The killed run is killed after 4 chunks, some 20 steps in: 100 steps cover it.
        proc = subprocess.Popen(["foa", "run", "--steps", "100", "--seed", "2", "--out", str(run), "--no-progress",
                                 "--no-figures"], stdout=fh, stderr=subprocess.STDOUT)
    yield proc, run, log
    if proc.poll() is None:
        proc.kill()
        proc.wait()


def test_killed_recorder_bag_is_repaired(tmp_path, uninterrupted):
    run = tmp_path / "killed"
    proc = subprocess.Popen(["foa", "run", "--steps", "400", "--seed", "2", "--out", str(run), "--no-progress",
                             "--no-figures", "--chunk-size", str(CHUNK)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    mcap_file = run / "bag" / "bag.mcap"
    deadline = time.monotonic() + 90
    while not (mcap_file.exists() and mcap_file.stat().st_size > 4 * CHUNK):
        assert proc.poll() is None, "the run ended before it could be killed"
        assert time.monotonic() < deadline, "the bag never grew"
        time.sleep(0.1)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    assert not (run / "bag" / "metadata.yaml").exists()     # killed: never finalised

    in_chunks = _complete_chunk_messages(mcap_file)
    out = subprocess.run(["foa", "repair", str(run / "bag"), "--out", str(tmp_path / "repaired")],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    repaired = bag_messages(tmp_path / "repaired")            # a complete bag: rosbags opens it
    assert len(repaired) >= in_chunks > 100

    full, full_run, full_log = uninterrupted
    assert full.wait(timeout=300) == 0, full_log.read_text()
    reference = canonical_messages(bag_messages(full_run / "bag"))
    kept = canonical_messages(repaired)
    # Same messages as the uninterrupted run's first part (compared as sets by time: a bag is read in log-time order).
    cut = max(t for _, t, _ in kept)
    assert cut < max(t for _, t, _ in reference), "the reference run ended before the killed run was killed"
    early = [m for m in reference if m[1] < cut - 10 ** 10]    # everything older than 10 s before the cut
    assert set(early) <= set(kept)
    assert set(kept) <= set(reference)

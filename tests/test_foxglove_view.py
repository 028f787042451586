"""The live view (`foa run --foxglove`, `foa replay --foxglove`): a WebSocket client on loopback
(the `websockets` package, Foxglove's protocol) subscribes and receives the estimate, its
2-sigma ellipse, truth, the USV, its GPS fix and the planned path; the bag a run records and the
estimates a replay writes are the same with and without the view. Every wait is bounded."""

import asyncio
import json
import math
import queue
import re
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from helpers import bag_messages, canonical_messages

STEPS = 12
SEED = 5
RUN_CHANNELS = {"/foa/auv/estimate": "foxglove.Odometry", "/foa/auv/estimate/ellipse": "foxglove.SceneUpdate",
                "/foa/auv/estimate/status": "foa.EstimateStatus", "/foa/auv/truth": "foxglove.Odometry",
                "/foa/usv": "foxglove.Odometry", "/foa/usv/gps": "foxglove.LocationFix",
                "/foa/planner/path": "foxglove.SceneUpdate", "/foa/tracks": "foxglove.SceneUpdate"}
WAIT_S = 90.0


# The live command starts with SIGINT as a terminal delivers Ctrl-C (default), whatever the
# suite was started with: a runner that starts it in the background without job control has
# SIGINT ignored, children inherit that, Python then installs no KeyboardInterrupt handler, and
# the SIGINT that ends the hold was lost (the hold ran its 60 s: "did not end within 60 s").
_WITH_DEFAULT_SIGINT = ("import os, signal, sys; signal.signal(signal.SIGINT, signal.SIG_DFL); "
                        "os.execvp(sys.argv[1], sys.argv[1:])")


class Command:
    """A `foa` subprocess whose stdout lines are read by a thread (waits on them are bounded)."""

    def __init__(self, *args):
        self.proc = subprocess.Popen([sys.executable, "-c", _WITH_DEFAULT_SIGINT, "foa", *args],
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.lines, self.seen = queue.Queue(), []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.proc.stdout:
            self.lines.put(line)

    def wait_line(self, pattern, timeout_s):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                line = self.lines.get(timeout=0.2)
            except queue.Empty:
                if self.proc.poll() is not None and self.lines.empty():
                    break
                continue
            self.seen.append(line)
            match = re.search(pattern, line)
            if match:
                return match
        pytest.fail(f"no line matching {pattern!r} within {timeout_s} s; output:\n{''.join(self.seen)}")

    def finish(self, timeout_s=60):
        try:
            self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            pytest.fail("foa did not exit")
        while not self.lines.empty():
            self.seen.append(self.lines.get())
        return self.proc.returncode, "".join(self.seen)


async def _receive(port, wanted, timeout_s):
    """{topic: [payload bytes]} and {topic: schemaName} from a Foxglove WebSocket server on
    127.0.0.1:port, subscribing to every advertised channel, until each of `wanted` has a message."""
    import websockets

    received, schemas, by_sub = {}, {}, {}
    deadline = time.monotonic() + timeout_s
    async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"],
                                  open_timeout=10, max_size=None) as ws:
        while set(wanted) - set(received):
            left = deadline - time.monotonic()
            if left <= 0:
                break
            try:
                frame = await asyncio.wait_for(ws.recv(), timeout=left)
            except asyncio.TimeoutError:
                break
            if isinstance(frame, str):
                op = json.loads(frame)
                if op.get("op") == "advertise":
                    subs = []
                    for channel in op["channels"]:
                        sub_id = len(by_sub) + 1
                        by_sub[sub_id] = channel["topic"]
                        schemas[channel["topic"]] = channel["schemaName"]
                        subs.append({"id": sub_id, "channelId": channel["id"]})
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
            elif frame[0] == 0x01:                 # message data: op, subscription id, log time, payload
                topic = by_sub.get(int.from_bytes(frame[1:5], "little"))
                received.setdefault(topic, []).append(bytes(frame[13:]))
    return received, schemas


def receive(port, wanted, timeout_s=WAIT_S):
    return asyncio.run(_receive(port, wanted, timeout_s))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("live")
    plain = Command("run", "--steps", str(STEPS), "--seed", str(SEED), "--out", str(base / "plain"),
                    "--no-progress", "--no-figures")
    live = Command("run", "--steps", str(STEPS), "--seed", str(SEED), "--out", str(base / "live"),
                   "--no-progress", "--no-figures", "--foxglove", "--foxglove-port", "0", "--foxglove-hold", "60")
    port = int(live.wait_line(r"live view on ws://127\.0\.0\.1:(\d+)", 60).group(1))
    received, schemas = receive(port, RUN_CHANNELS)
    live.wait_line(r"live view: holding", 120)
    live.proc.send_signal(signal.SIGINT)          # ends the hold
    live_rc, live_out = live.finish(180)
    plain_rc, plain_out = plain.finish(240)
    assert plain_rc == 0, plain_out
    assert live_rc == 0, live_out
    return base, received, schemas, port, live_out


# On a fresh clone's first suite run the live run has been seen not to end within 60 s of the
# SIGINT that ends its hold (CI of 65e332b; it passes warm): one rerun, and a longer wait.
@pytest.mark.flaky(reruns=1)
def test_run_serves_every_channel_with_foxglove_schemas(runs):
    _, received, schemas, port, out = runs
    assert port > 0
    missing = sorted(set(RUN_CHANNELS) - set(received))
    assert not missing, f"no message on {missing}; got {sorted(received)}"
    for topic, schema in RUN_CHANNELS.items():
        assert schemas[topic] == schema, topic
        assert all(len(p) > 0 for p in received[topic]), topic
    status = [json.loads(p) for p in received["/foa/auv/estimate/status"]]
    assert {"status", "x", "y", "std_x", "track_id"} <= set(status[-1])
    assert any(s["status"] in ("tracking", "degraded") for s in status)


@pytest.mark.flaky(reruns=1)
def test_live_view_does_not_change_the_recorded_bag(runs):
    base = runs[0]
    plain = canonical_messages(bag_messages(base / "plain" / "bag"))
    live = canonical_messages(bag_messages(base / "live" / "bag"))
    assert len(plain) > 10 * STEPS
    assert live == plain
    assert (base / "live" / "config.yaml").read_text() == (base / "plain" / "config.yaml").read_text()


def test_replay_serves_estimate_truth_and_path_and_writes_the_same_estimates(runs, tmp_path):
    base = runs[0]
    wanted = {"/foa/auv/estimate", "/foa/auv/estimate/ellipse", "/foa/auv/truth", "/foa/usv", "/foa/usv/gps",
              "/foa/planner/path"}
    # (the replay without the view runs beside it, in a domain of its own)
    plain = Command("replay", str(base / "plain" / "bag"), "--out", str(tmp_path / "plain"), "--no-progress")
    live = Command("replay", str(base / "plain" / "bag"), "--out", str(tmp_path / "live"), "--no-progress",
                   "--foxglove", "--foxglove-port", "0", "--foxglove-hold", "60")
    port = int(live.wait_line(r"live view on ws://127\.0\.0\.1:(\d+)", 60).group(1))
    received, _ = receive(port, wanted)
    live.wait_line(r"live view: holding", 120)
    live.proc.send_signal(signal.SIGINT)          # ends the hold
    rc, out = live.finish(180)
    assert rc == 0, out
    assert not sorted(wanted - set(received)), f"got {sorted(received)}"
    plain_rc, plain_out = plain.finish(120)
    assert plain_rc == 0, plain_out
    assert (tmp_path / "live" / "estimates.csv").read_text() == (tmp_path / "plain" / "estimates.csv").read_text()


def test_busy_port_is_refused_in_one_line(tmp_path):
    from foa_bringup.live_view import LiveView

    view = LiveView(0)
    try:
        result = subprocess.run(["foa", "run", "--steps", "2", "--out", str(tmp_path / "r"), "--foxglove",
                                 "--foxglove-port", str(view.port)], capture_output=True, text=True, timeout=60)
    finally:
        view.close()
    assert result.returncode == 2, result.stdout + result.stderr
    assert "--foxglove-port" in result.stderr and "Traceback" not in result.stderr
    assert not (tmp_path / "r").exists()


def test_two_sigma_ellipse():
    from foa_bringup.live_view import horizontal_ellipse

    cov = np.array([[40.0, 12.0], [12.0, 9.0]])
    ring = np.array(horizontal_ellipse(10.0, -5.0, cov)) - [10.0, -5.0]
    assert math.isclose(ring[0, 0], ring[-1, 0]) and math.isclose(ring[0, 1], ring[-1, 1])   # closed
    mahalanobis = np.einsum("ni,ij,nj->n", ring, np.linalg.inv(cov), ring)
    np.testing.assert_allclose(mahalanobis, 4.0, rtol=1e-9)
    assert horizontal_ellipse(0, 0, [[-1.0, 0.0], [0.0, 1.0]]) == []
    assert horizontal_ellipse(0, 0, [[float("nan"), 0.0], [0.0, 1.0]]) == []


def test_layout_file_shows_the_served_channels():
    from conftest import REPO_ROOT

    layout = json.loads((REPO_ROOT / "foa_bringup" / "config" / "foxglove_layout.json").read_text())
    panels = layout["configById"]
    scene = next(v for k, v in panels.items() if k.startswith("3D!"))
    assert set(scene["topics"]) <= set(RUN_CHANNELS)
    assert scene["followTf"] == "enu"
    named = json.dumps(panels)
    for topic in ("/foa/auv/estimate/status", "/foa/usv/gps"):
        assert topic in named


def test_usv_from_gps_without_truth_and_unknown_covariance():
    """A bag without USV truth (e.g. a vehicle's): the USV is the GPS fix in enu (the datum's
    origin here); an estimate whose covariance is unknown (-1) gives a status, no ellipse."""
    from sensor_msgs.msg import NavSatFix

    from foa_bringup.live_view import LiveView
    from foa_interfaces.msg import AuvStateEstimate

    view = LiveView(0, datum=[36.8, -121.9, 0.0])
    try:
        fix = NavSatFix()
        fix.header.stamp.sec = 3
        fix.latitude, fix.longitude, fix.altitude = 36.8, -121.9, 0.0
        fix.status.status = fix.status.STATUS_FIX      # (a NavSatFix() says STATUS_UNKNOWN: no enu point then)
        view.observe("/usv/gps/fix", "sensor_msgs/msg/NavSatFix", 3_000_000_000, fix)
        estimate = AuvStateEstimate()
        estimate.header.stamp.sec = 3
        estimate.covariance[0] = -1.0
        view.observe("/auv/estimate", "foa_interfaces/msg/AuvStateEstimate", 3_000_000_000, estimate)
        assert view.failed == ""
        assert {"/foa/usv", "/foa/usv/gps", "/foa/auv/estimate/status"} <= set(view._last)
        assert "/foa/auv/estimate/ellipse" not in view._last and "/foa/auv/estimate" not in view._last
        np.testing.assert_allclose(view._tracks["usv"][-1], [0.0, 0.0, 0.0], atol=1e-6)
    finally:
        view.close()

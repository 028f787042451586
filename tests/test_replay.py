"""`foa replay`: a bag written by a third-party writer replays into the estimator, tracks the
truth with the defaults, gives the same estimates as publishing the same messages live and as
FoaTracker fed the bag's inputs directly, deterministically, and bad bags get a clear
message."""

import os
import pathlib
import subprocess
import time

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.executors import SingleThreadedExecutor
from rclpy.serialization import deserialize_message
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin

from conftest import TEST_DOMAIN_ID
from foa_bringup.bags import read_messages, typestore
from foa_bringup.replay import ReplayError, replay
from foa_common.qos import SENSOR_QOS
from foa_estimator.node import EstimatorNode
from foa_interfaces.msg import AuvStateEstimate
from helpers import spin_until
from rclpy.parameter import Parameter
from scenario import Scenario
from third_party_bag import write_bag

DATUM = "-p", "datum:=[36.80, -121.90, 0.0]"     # the bags' datum (tests/third_party_bag.py)
PARAMS = ["-p", "accel_noise_variance:=1e-6", *DATUM]


def _scenario():
    return Scenario(steps=45, seed=3, foa_noise=True, sound_speed_std=1.0, gps_position_std=0.5,
                    gps_velocity_std=0.02, auv_accel_variance=1e-6, depth_loss=0.2, usv_pattern="orbit")


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    path = tmp_path_factory.mktemp("bags") / "third_party"
    counts, truth = write_bag(path, _scenario())
    return path, counts, truth


@pytest.fixture(scope="module")
def replayed(bag, tmp_path_factory):
    """The bag replayed once with PARAMS: (ReplayResult, output folder); the tests below that
    look at one replay's output share it."""
    out = tmp_path_factory.mktemp("replayed") / "out"
    return replay(bag[0], out, PARAMS, progress=False), out


def _estimates_from_bag(path):
    with AnyReader([pathlib.Path(path)], default_typestore=typestore()) as reader:
        conns = [c for c in reader.connections if c.topic == "/auv/estimate"]
        return [(t, bytes(raw)) for _, t, raw in reader.messages(connections=conns)]


def test_third_party_bag_replays_and_output_reopens(bag, replayed):
    path, counts, truth = bag
    result, folder = replayed
    assert result.ignored_topics == ("/extra/chatter",)
    assert result.messages_played["/usv/acoustic/foa"] == counts["/usv/acoustic/foa"]
    assert result.estimates > 10
    out = folder / "estimates"
    assert (out / "metadata.yaml").exists()
    rows = (folder / "estimates.csv").read_text().splitlines()
    assert len(rows) == result.estimates + 1
    # rosbags reads it ...
    assert len(_estimates_from_bag(out)) == result.estimates
    # ... and so does mcap-ros2-support.
    mcap_file = next(out.glob("*.mcap"))
    with open(mcap_file, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        decoded = [m for _, ch, _, m in reader.iter_decoded_messages(topics=["/auv/estimate"])]
    assert len(decoded) == result.estimates
    last = decoded[-1]
    assert np.isfinite(last.position.x)


def test_third_party_bag_replay_tracks_the_truth(bag, replayed):
    _, _, truth = bag
    folder = replayed[1]
    decoded = [deserialize_message(raw, AuvStateEstimate) for _, raw in _estimates_from_bag(folder / "estimates")]
    last = decoded[-1]
    stamp = last.header.stamp.sec + last.header.stamp.nanosec * 1e-9
    k = int(round((stamp - 0.0) / 3.0))
    err = np.linalg.norm(np.array([last.position.x, last.position.y, last.position.z]) - truth[k][:3])
    assert err < 15.0


def _stamp(msg):
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def _direct_estimates(path, datum):
    """The bag's inputs fed to FoaTracker directly, without ROS and without the node's own
    conversion and association code: fixes to enu with pymap3d (the hydrophone at the sea surface), the USV state at each FOA by
    linear interpolation between the GPS samples around its stamp (the larger covariance of
    the two), depth reports and FOAs in stamp order. Returns [(stamp ns, Estimate)] of the
    estimates the node publishes (those with a state)."""
    import pymap3d

    from foa_estimator import DepthObservation, EstimatorConfig, FoaObservation, FoaTracker

    topics = {"/usv/gps/fix", "/usv/gps/vel", "/usv/acoustic/foa", "/usv/acoustic/depth"}
    with AnyReader([pathlib.Path(path)], default_typestore=typestore()) as reader:
        conns = [c for c in reader.connections if c.topic in topics]
        messages = [(c.topic, reader.deserialize(raw, c.msgtype)) for c, _, raw in reader.messages(connections=conns)]

    def samples(topic, value, cov):
        return sorted(((_stamp(m) * 1e-9, value(m), cov(m)) for t, m in messages if t == topic), key=lambda s: s[0])

    # (usv_height sea_surface, the node's default: the hydrophone at z = 0, the horizontal from
    # the fix at the datum's altitude, the vertical variance usv_heave_std's 2^2 m^2)
    def position(m):
        east, north, _ = pymap3d.geodetic2enu(m.latitude, m.longitude, datum[2], *datum)
        return np.array([east, north, 0.0])

    def position_cov(m):
        cov = np.asarray(m.position_covariance, float).reshape(3, 3).copy()
        cov[2, :], cov[:, 2] = 0.0, 0.0
        cov[2, 2] = 2.0 ** 2
        return cov

    fixes = samples("/usv/gps/fix", position, position_cov)
    vels = samples("/usv/gps/vel", lambda m: np.array([m.twist.twist.linear.x, m.twist.twist.linear.y,
                                                       m.twist.twist.linear.z]),
                   lambda m: np.asarray(m.twist.covariance, float).reshape(6, 6)[:3, :3])

    def at(stream, t):
        i = int(np.searchsorted([s[0] for s in stream], t))
        (t0, a, ca), (t1, b, cb) = stream[i - 1], stream[i]
        w = (t - t0) / (t1 - t0)
        return (1 - w) * a + w * b, np.maximum(ca, cb)

    tracker = FoaTracker(EstimatorConfig(accel_noise_variance=1e-6))   # PARAMS' override
    out = []
    events = sorted(((_stamp(m), t != "/usv/acoustic/depth", t, m) for t, m in messages
                     if t in ("/usv/acoustic/foa", "/usv/acoustic/depth")), key=lambda e: e[:2])
    for ns, _, topic, m in events:
        if topic == "/usv/acoustic/depth":
            tracker.add_depth(DepthObservation(ns * 1e-9, m.depth, m.depth_variance, m.sequence))
            continue
        t = ns * 1e-9
        (p, p_cov), (v, v_cov) = at(fixes, t), at(vels, t)
        estimate = tracker.add_foa(FoaObservation(t, m.frequency, m.carrier_frequency, m.frequency_variance, p, v,
                                                  p_cov, v_cov, m.ping_sequence))
        if estimate is not None and estimate.x is not None:
            out.append((ns, estimate))
    return out


def test_replay_equals_direct_tracker(bag, replayed):
    """The node (its parameter defaults, GPS association, depth handling) and FoaTracker with
    EstimatorConfig's defaults run the same core on the same inputs: the same estimates."""
    path = bag[0]
    node = [deserialize_message(raw, AuvStateEstimate) for _, raw in _estimates_from_bag(replayed[1] / "estimates")]
    direct = _direct_estimates(path, (36.80, -121.90, 0.0))
    assert len(node) == len(direct) > 30
    for msg, (ns, e) in zip(node, direct):
        assert _stamp(msg) == ns
        assert (msg.status, msg.num_foa_used, msg.num_depth_used, msg.hypotheses) == (e.status, e.num_foa, e.num_depth,
                                                                                    e.hypotheses)
        x = [msg.position.x, msg.position.y, msg.position.z, msg.velocity.x, msg.velocity.y, msg.velocity.z]
        np.testing.assert_allclose(x, e.x, rtol=0, atol=1e-6)
        np.testing.assert_allclose(np.reshape(msg.covariance, (6, 6)), 0.5 * (e.P + e.P.T), rtol=1e-6, atol=1e-9)


def test_replay_is_deterministic(bag, replayed, tmp_path):
    path, _, _ = bag
    a = replayed[1]
    replay(path, tmp_path / "b", PARAMS, progress=False)
    assert _estimates_from_bag(a / "estimates") == _estimates_from_bag(tmp_path / "b" / "estimates")
    assert (a / "estimates.csv").read_text() == (tmp_path / "b" / "estimates.csv").read_text()


def test_replay_equals_publishing_live(bag, replayed, ros_context):
    import rclpy

    path, _, _ = bag
    replayed = [deserialize_message(raw, AuvStateEstimate)
                for _, raw in _estimates_from_bag(replayed[1] / "estimates")]

    node = EstimatorNode(context=ros_context, parameter_overrides=[Parameter("accel_noise_variance", value=1e-6),
                                                                   Parameter("datum", value=[36.80, -121.90, 0.0])])
    driver = rclpy.create_node("live_driver", context=ros_context)
    from foa_bringup.replay import INPUTS
    pubs = {node.params[param]: driver.create_publisher(cls, node.params[param], SENSOR_QOS) for param, cls in INPUTS.items()}
    live = []
    driver.create_subscription(AuvStateEstimate, "/auv/estimate", live.append, SENSOR_QOS)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    executor.add_node(driver)
    spin_until(executor, lambda: all(p.get_subscription_count() > 0 for p in pubs.values())
               and driver.count_publishers("/auv/estimate") > 0, 10.0, "live estimator never matched")
    for msg in read_messages(path, topics=set(pubs)):
        pub = pubs[msg.topic]
        pub.publish(deserialize_message(msg.raw, pub.msg_type))
        before = node.lockstep.received(msg.topic)
        spin_until(executor, lambda: node.lockstep.received(msg.topic) > before, 60.0, "live message lost")
    spin_until(executor, lambda: len(live) >= len(replayed), 10.0,
               lambda: f"live run gave {len(live)} estimates, replay {len(replayed)}")
    executor.shutdown()
    node.destroy_node()        # its writers leave the domain now, not when the lease expires
    driver.destroy_node()
    assert len(live) == len(replayed)
    for a, b in zip(live, replayed):
        # NaN != NaN: the NIS is NaN on the first estimate of a track in both runs.
        assert np.isnan(a.normalized_innovation_squared) == np.isnan(b.normalized_innovation_squared)
        if np.isnan(a.normalized_innovation_squared):
            a.normalized_innovation_squared = b.normalized_innovation_squared = 0.0
        assert a == b


def test_bag_without_foa_topic_is_refused(tmp_path):
    from rosbags.rosbag2 import Writer

    store = typestore()
    path = tmp_path / "no_foa"
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection("/chatter", "std_msgs/msg/String", typestore=store)
        writer.write(conn, 1, store.serialize_cdr(store.types["std_msgs/msg/String"](data="x"), "std_msgs/msg/String"))
    with pytest.raises(ReplayError, match="no FOA topic"):
        replay(path, tmp_path / "out", progress=False)


@pytest.mark.parametrize("dropped, what", [("/usv/gps/vel", "GPS velocity"), ("/usv/gps/fix", "GPS fix")])
def test_bag_without_gps_is_refused_at_once(bag, tmp_path, dropped, what):
    # (was: a 60 s wait for the estimator to match the player, then exit 1)
    from rosbags.rosbag2 import Reader, Writer

    path, _, _ = bag
    out = tmp_path / "no_gps"
    with Reader(path) as reader, Writer(out, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {c.id: writer.add_connection(c.topic, c.msgtype, typestore=typestore())
                 for c in reader.connections if c.topic != dropped}
        for c, t, raw in reader.messages():
            if c.id in conns:
                writer.write(conns[c.id], t, raw)
    start = time.monotonic()
    with pytest.raises(ReplayError, match=f"no {what} topic {dropped}"):
        replay(out, tmp_path / "out", PARAMS, progress=False)
    assert time.monotonic() - start < 30.0


def test_bag_with_no_complete_chunk_is_refused_clearly(bag, tmp_path):
    import shutil

    path, _, _ = bag
    damaged = tmp_path / "damaged"
    shutil.copytree(path, damaged)
    mcap_file = next(damaged.glob("*.mcap"))
    mcap_file.write_bytes(mcap_file.read_bytes()[:2000])
    with pytest.raises(ReplayError, match="cannot open bag"):
        replay(damaged, tmp_path / "out", progress=False)


def test_missing_bag_is_refused(tmp_path):
    with pytest.raises(ReplayError, match="cannot open bag"):
        replay(tmp_path / "nothing_here", tmp_path / "out", progress=False)


def test_sqlite3_bag_replays(tmp_path):
    path = tmp_path / "sqlite_bag"
    write_bag(path, Scenario(steps=20, seed=1, usv_pattern="orbit", depth_std=0.01), storage=StoragePlugin.SQLITE3,
              extra_topic=False)
    result = replay(path, tmp_path / "out", ["-p", "accel_noise_variance:=1e-8", *DATUM], progress=False)
    assert result.messages_played["/usv/acoustic/foa"] == 20


def test_cli_replay_prints_summary(bag, tmp_path):
    path, _, _ = bag
    env = {**os.environ, "ROS_DOMAIN_ID": str(TEST_DOMAIN_ID)}
    proc = subprocess.run(["foa", "replay", str(path), "--out", str(tmp_path / "cli"), "--no-progress",
                           "-p", "estimator.accel_noise_variance:=1e-6", "-p", "estimator.datum=[36.80,-121.90,0.0]"],
                          capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 0, proc.stderr
    assert "ignored topics (not estimator inputs): /extra/chatter" in proc.stdout
    assert "estimates ->" in proc.stdout


def test_truncated_bag_replays_what_can_be_read(tmp_path):
    # rosbags writes MCAP chunks of about 1 MiB: this bag needs several for a cut to leave
    # complete ones (3 kB of an ignored topic per ping: a chunk holds some 280 pings).
    damaged = tmp_path / "damaged"
    counts, _ = write_bag(damaged, Scenario(steps=600, t0=1.0, seed=2, usv_pattern="orbit", depth_std=0.01),
                          extra_topic=False, bulk_bytes=3000)
    mcap_file = next(damaged.glob("*.mcap"))
    data = mcap_file.read_bytes()
    assert len(data) > 2 * 2 ** 20
    mcap_file.write_bytes(data[: int(len(data) * 0.75)])    # a recorder killed mid-run
    result = replay(damaged, tmp_path / "out", ["-p", "accel_noise_variance:=1e-8", *DATUM], progress=False)
    assert "damaged" in result.read_error
    played = result.messages_played["/usv/acoustic/foa"]
    assert 0 < played < counts["/usv/acoustic/foa"]
    assert result.estimates > 0


def test_rate_mode_drives_an_estimator_in_another_process(tmp_path, ros_context):
    import rclpy

    from foa_bringup.replay import play_at_rate

    path = tmp_path / "rate_bag"
    write_bag(path, Scenario(steps=25, seed=1, usv_pattern="orbit", depth_std=0.01), extra_topic=False)
    env = {**os.environ, "ROS_DOMAIN_ID": str(TEST_DOMAIN_ID)}
    estimator = subprocess.Popen(["estimator_node", "--ros-args", "-p", "accel_noise_variance:=1e-8", *DATUM,
                                  "-p", "use_sim_time:=true"], env=env, stdout=subprocess.PIPE,
                                 stderr=subprocess.STDOUT, text=True, start_new_session=True)
    listener = rclpy.create_node("rate_listener", context=ros_context)
    received = []
    listener.create_subscription(AuvStateEstimate, "/auv/estimate", received.append, SENSOR_QOS)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(listener)
    try:
        spin_until(executor, lambda: listener.count_subscribers("/usv/acoustic/foa") > 0
                   and listener.count_publishers("/auv/estimate") > 0, 20.0, "estimator_node did not come up")
        played = play_at_rate(path, 25.0)
        assert played > 100
        spin_until(executor, lambda: len(received) >= 5, 60.0, lambda: f"only {len(received)} estimates")
    finally:
        import signal

        os.killpg(estimator.pid, signal.SIGINT)
        estimator.communicate(timeout=20)
        executor.shutdown()

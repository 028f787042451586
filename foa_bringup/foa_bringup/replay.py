"""`foa replay`: play a rosbag2 bag into estimator_node and record what it estimates.

Lockstep (default): the bag player and the estimator run in one process on one executor. The
player cuts the bag into steps, each ending at an FOA; for every step it publishes the step's
sensor messages on their topics (over DDS, as a live driver would), acknowledges the step with
its publish counts (foa_common.lockstep), ticks /clock, and waits until the estimator has
acknowledged the step and every estimate it announced has arrived. So the replay runs as fast
as the estimator allows and its output is a function of the bag and the parameters alone.

--rate R: plays the bag on /clock at R x real time, paced by wall time, for an estimator
running in another process (nothing is recorded then).
"""

from __future__ import annotations

import csv
import math
import pathlib
import time
from collections import Counter
from dataclasses import dataclass, field

from geometry_msgs.msg import TwistWithCovarianceStamped
from nav_msgs.msg import Odometry
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import NavSatFix

from foa_bringup.bags import BagReadError, BagWriter, bag_topics, read_messages
from foa_common.lockstep import ACK_TOPIC, CLOCK_TOPIC, ns_to_time
from foa_common.qos import CLOCK_QOS, HANDSHAKE_QOS, SENSOR_QOS, STATE_QOS
from foa_interfaces.msg import AuvStateEstimate, DepthReport, FoaMeasurement, SimStepAck

PLAYER = "bag_player"
# Estimator input parameter -> message class (the estimator's resolved topic names are used).
INPUTS = {"foa_topic": FoaMeasurement, "depth_topic": DepthReport, "gps_fix_topic": NavSatFix,
          "gps_vel_topic": TwistWithCovarianceStamped}
OUTPUTS = {"estimate_topic": ("foa_interfaces/msg/AuvStateEstimate", AuvStateEstimate),
           "odometry_topic": ("nav_msgs/msg/Odometry", Odometry)}
CSV_COLUMNS = ["stamp", "status", "x", "y", "z", "vx", "vy", "vz", "std_x", "std_y", "std_z",
               "std_vx", "std_vy", "std_vz", "crlb_x", "crlb_y", "crlb_z", "num_foa_used",
               "num_depth_used", "nis"]


class ReplayError(RuntimeError):
    pass


class ReplayStranger(ReplayError):
    """Something the replay did not start publishes on one of its topics."""


class ReplayInputError(ReplayError):
    """The bag cannot be replayed as given (missing, unreadable, no FOA topic, wrong types)."""


@dataclass
class ReplayResult:
    steps: int = 0
    messages_played: Counter = field(default_factory=Counter)
    estimates: int = 0
    ignored_topics: tuple = ()
    depth_topic: str = ""           # the estimator's depth input (messages_played says how many it got)
    read_error: str = ""
    counters: dict = field(default_factory=dict)
    wall_time: float = 0.0
    sim_time: float = 0.0
    first_estimate_time: float = float("nan")     # bag time of the first estimate [s]
    status_counts: dict = field(default_factory=dict)   # estimate status name -> count


def status_counts(estimates) -> dict:
    """{status name: count} of AuvStateEstimate messages (names from the message's constants)."""
    names = {getattr(AuvStateEstimate, k): k[len("STATUS_"):].lower() for k in dir(AuvStateEstimate)
             if k.startswith("STATUS_") and isinstance(getattr(AuvStateEstimate, k), int)}
    counts = Counter(names.get(e.status, str(e.status)) for e in estimates)
    return {name: counts[name] for name in sorted(counts, key=lambda n: -counts[n])}


class BagPlayer(Node):
    """Publishes bag messages on their topics, acknowledges steps, ticks /clock, and keeps
    the estimator's outputs."""

    def __init__(self, inputs: dict, outputs: dict, **kwargs):
        super().__init__(PLAYER, **kwargs)
        self.pubs = {topic: self.create_publisher(cls, topic, SENSOR_QOS) for topic, cls in inputs.items()}
        self.published = Counter()
        self.clock_pub = self.create_publisher(Clock, CLOCK_TOPIC, CLOCK_QOS)
        self.ack_pub = self.create_publisher(SimStepAck, ACK_TOPIC, HANDSHAKE_QOS)
        self.acks = {}
        self.ready = False
        self.create_subscription(SimStepAck, ACK_TOPIC, self._on_ack, HANDSHAKE_QOS)
        self.received = {topic: [] for topic in outputs}
        self.output_subs = [self.create_subscription(cls, topic, self.received[topic].append, STATE_QOS, raw=True)
                            for topic, (_, cls) in outputs.items()]

    def _on_ack(self, ack: SimStepAck):
        if ack.participant == "estimator":
            if ack.step == SimStepAck.STEP_READY:
                self.ready = True
            else:
                self.acks[ack.step] = dict(zip(ack.topics, ack.published_counts))

    def matched(self) -> bool:
        return (self.ready and all(p.get_subscription_count() > 0 for p in self.pubs.values())
                and self.clock_pub.get_subscription_count() > 0 and self.ack_pub.get_subscription_count() > 1
                and all(s.get_publisher_count() > 0 for s in self.output_subs))

    def play_step(self, step: int, messages, tick_ns: int):
        for msg in messages:
            self.pubs[msg.topic].publish(deserialize_message(msg.raw, self.pubs[msg.topic].msg_type))
            self.published[msg.topic] += 1
        ack = SimStepAck()
        ns_to_time(tick_ns, ack.header.stamp)
        ack.participant = PLAYER
        ack.step = step
        ack.topics = list(self.pubs)
        ack.published_counts = [self.published[t] for t in self.pubs]
        self.ack_pub.publish(ack)
        clock = Clock()
        ns_to_time(tick_ns, clock.clock)
        self.clock_pub.publish(clock)

    def step_done(self, step: int) -> bool:
        announced = self.acks.get(step)
        if announced is None:
            return False
        return all(len(self.received[t]) >= announced.get(t, 0) for t in self.received)


def _split_steps(messages, foa_topic):
    """Groups of messages, each ending at an FOA (a trailing group without one too)."""
    group = []
    for msg in messages:
        group.append(msg)
        if msg.topic == foa_topic:
            yield group
            group = []
    if group:
        yield group


def _spin_until(executor, predicate, timeout_s, what, guard=None):
    deadline = time.monotonic() + timeout_s
    last_guard = 0.0
    while not predicate():
        now = time.monotonic()
        if guard is not None and now - last_guard > 0.25:
            last_guard = now
            _check_guard(guard)
        if now > deadline:
            raise ReplayError(f"replay stalled: {what} (waited {timeout_s} s)")
        executor.spin_once(timeout_sec=0.02)


def _check_guard(guard):
    stranger = guard.check()
    if stranger:
        raise ReplayStranger(f"{stranger} (DDS domain {guard.domain_id}); replay stopped")


def replay_provenance(bag) -> dict:
    """What a replay's estimates bag records of the bag it replayed: its path, and, where it is
    a `foa run` bag, its seed and the digest of its run config (bags.run_config_digest)."""
    from foa_bringup.bags import bag_custom_data, run_config_digest

    try:
        custom = bag_custom_data(bag)
    except Exception:          # an unreadable bag's metadata: the path alone
        custom = {}
    out = {"replayed_bag": str(pathlib.Path(bag).resolve())}
    if custom.get("seed") is not None:
        out["replayed_seed"] = str(custom["seed"])
    digest = run_config_digest(custom)
    if digest:
        out["replayed_config"] = digest
    return out


def replay(bag, out_dir, ros_args=(), progress=True, timeout_s=60.0, domain_id=None,
           parameters=None, live=None) -> ReplayResult:
    """Replay `bag` into a fresh estimator_node; write out_dir/estimates (MCAP bag) and
    out_dir/estimates.csv. ros_args: the estimator's --ros-args (params files, -p, -r);
    parameters: {name: value} overrides of the estimator's parameters (checked by the caller).
    domain_id: the DDS domain (default: a private one, leased for the replay).
    live: a foa_bringup.live_view.LiveView shown, step by step, the bag's GPS, truth and
    planned path and the estimates (it only observes: the output is the same without it)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from foa_common.isolation import StrangerGuard, lease_domain
    from foa_estimator.node import EstimatorNode

    out_dir = pathlib.Path(out_dir)
    bag_out = out_dir / "estimates"
    if bag_out.exists():
        raise ReplayInputError(f"{bag_out} exists already: choose another --out folder")
    result = ReplayResult()
    available = _bag_topics_or_refuse(bag)
    out_dir.mkdir(parents=True, exist_ok=True)
    lease = lease_domain() if domain_id is None else None
    domain_id = lease.domain_id if lease is not None else domain_id
    context = Context()
    init_args = ["foa_replay", "--ros-args", *ros_args] if ros_args else None
    rclpy.init(context=context, args=init_args, domain_id=domain_id)
    writer = None
    try:
        estimator = EstimatorNode(context=context, parameter_overrides=[
            *(Parameter(k, value=v) for k, v in (parameters or {}).items()),
            Parameter("lockstep", value=True), Parameter("step_period", value=0.0),
            Parameter("lockstep_upstream", value=[PLAYER])])
        inputs = {estimator.resolve_topic_name(estimator.params[param]): cls for param, cls in INPUTS.items()}
        outputs = {estimator.resolve_topic_name(estimator.params[param]): spec for param, spec in OUTPUTS.items()}
        foa_topic = estimator.resolve_topic_name(estimator.params["foa_topic"])
        missing = [t for t in inputs if t not in available]
        if foa_topic in missing:
            raise ReplayInputError(f"bag {bag} has no FOA topic {foa_topic} (it has: {sorted(available)}); "
                                   "remap with -r if it is there under another name")
        for topic, cls in inputs.items():
            want = f"{cls.__module__.split('.')[0]}/msg/{cls.__name__}"
            if topic in available and available[topic] != want:
                raise ReplayInputError(f"bag {bag}: topic {topic} has type {available[topic]}, the estimator "
                                       f"reads {want} there (remap with -r, or fix the bag)")
        # Every FOA needs the USV's position and velocity at its stamp (the FOA model's
        # nuisances): without the GPS fix or velocity stream nothing can be estimated. Depth
        # may be missing (the estimate is then only weakly determined in z).
        for param, what in (("gps_fix_topic", "GPS fix"), ("gps_vel_topic", "GPS velocity")):
            topic = estimator.resolve_topic_name(estimator.params[param])
            if topic in missing:
                raise ReplayInputError(f"bag {bag} has no {what} topic {topic} (it has: {sorted(available)}); the "
                                       "estimator needs the USV's position and velocity at every FOA: remap with "
                                       "-r if it is there under another name")
        result.ignored_topics = tuple(sorted(set(available) - set(inputs)))
        result.depth_topic = estimator.resolve_topic_name(estimator.params["depth_topic"])
        for topic in missing:
            inputs.pop(topic)
        player = BagPlayer(inputs, outputs, context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(estimator)
        executor.add_node(player)
        guard = StrangerGuard([estimator, player], (PLAYER, estimator.get_name()), shared_participant=True,
                              domain_id=domain_id)
        _spin_until(executor, player.matched, timeout_s, "the estimator never matched the player's topics", guard)
        stranger = guard.preflight(executor)
        if stranger:
            raise ReplayStranger(f"{stranger} (DDS domain {domain_id}); nothing was replayed")
        # Provenance: `foa metrics OUT --truth BAG` checks the truth bag is the one replayed.
        writer = BagWriter(bag_out, custom_data=replay_provenance(bag))
        messages = []
        try:
            for msg in read_messages(bag, topics=set(inputs)):
                messages.append(msg)
        except BagReadError as exc:       # keep what was read before the damage
            result.read_error = str(exc)
        messages.sort(key=lambda m: m.log_time_ns)   # a scan reads chunks in file order
        if not messages:
            raise ReplayInputError(f"bag {bag} holds no messages on {sorted(inputs)}"
                              + (f" ({result.read_error})" if result.read_error else ""))
        steps = list(_split_steps(messages, foa_topic))
        shown = _LiveFeed(live, bag, available, estimator, outputs) if live is not None else None
        iterator = steps
        if progress:
            from tqdm import tqdm

            iterator = tqdm(steps, desc="replay", unit="step")
        written = {t: 0 for t in outputs}
        start = time.perf_counter()
        tick_ns = 0
        for step, group in enumerate(iterator):
            tick_ns = max(tick_ns + 1, max(m.log_time_ns for m in group))
            _check_guard(guard)
            player.play_step(step, group, tick_ns)
            _spin_until(executor, lambda: player.step_done(step), timeout_s,
                        f"no acknowledgement of step {step} from the estimator", guard)
            if shown is not None:
                shown.inputs(group, tick_ns)
            for topic, (msgtype, cls) in outputs.items():
                for raw in player.received[topic][written[topic]:]:
                    stamp = deserialize_message(raw, cls).header.stamp
                    writer.write_raw_ros(topic, msgtype, stamp.sec * 1_000_000_000 + stamp.nanosec, raw)
                if shown is not None:
                    shown.outputs(topic, msgtype, tick_ns, player.received[topic][written[topic]:])
                written[topic] = len(player.received[topic])
        result.wall_time = time.perf_counter() - start
        result.sim_time = (messages[-1].log_time_ns - messages[0].log_time_ns) * 1e-9
        result.steps = len(steps)
        result.messages_played = Counter(player.published)
        estimate_topic = next(iter(outputs))
        estimates = [deserialize_message(raw, AuvStateEstimate) for raw in player.received[estimate_topic]]
        result.estimates = len(estimates)
        result.status_counts = status_counts(estimates)
        if estimates:
            stamp = estimates[0].header.stamp
            result.first_estimate_time = stamp.sec + stamp.nanosec * 1e-9 - messages[0].log_time_ns * 1e-9
        result.counters = dict(estimator.all_counters())
        write_csv(out_dir / "estimates.csv", estimates)
        executor.shutdown()
        player.destroy_node()
        estimator.destroy_node()
        return result
    finally:
        if writer is not None:
            writer.close()
        rclpy.try_shutdown(context=context)
        context.destroy()
        if lease is not None:
            lease.release()


class _LiveFeed:
    """What a replay shows in its live view: each step's GPS fixes and the bag's truth and
    planned path up to the step's tick (in log-time order), then the step's estimates."""

    EXTRA = ("auv_truth", "usv_truth", "planned_path")

    def __init__(self, view, bag, available, estimator, outputs):
        from foa_bringup.bags import typestore

        self.view = view
        self.store = typestore()
        estimate_topic = next(iter(outputs))
        gps = estimator.resolve_topic_name(estimator.params["gps_fix_topic"])
        view.set_topics({"estimate": estimate_topic, "usv_gps": gps})
        extra = {view.topics[role] for role in self.EXTRA} & set(available)
        self.extra = []
        if extra:
            try:
                for msg in read_messages(bag, topics=extra):
                    self.extra.append(msg)
            except BagReadError:
                pass          # the view shows what could be read
        self.extra.sort(key=lambda m: m.log_time_ns)
        self.next_extra = 0

    def _show(self, topic, msgtype, log_ns, raw):
        if topic in self.view._role:
            self.view.observe(topic, msgtype, log_ns, self.store.deserialize_cdr(raw, msgtype))

    def inputs(self, group, tick_ns):
        while self.next_extra < len(self.extra) and self.extra[self.next_extra].log_time_ns <= tick_ns:
            msg = self.extra[self.next_extra]
            self._show(msg.topic, msg.msgtype, msg.log_time_ns, msg.raw)
            self.next_extra += 1
        for msg in group:
            self._show(msg.topic, msg.msgtype, msg.log_time_ns, msg.raw)

    def outputs(self, topic, msgtype, tick_ns, raws):
        for raw in raws:
            self._show(topic, msgtype, tick_ns, raw)


def write_csv(path, estimates):
    with open(path, "w", newline="", encoding="utf-8") as fh:
        out = csv.writer(fh)
        out.writerow(CSV_COLUMNS)
        for e in estimates:
            cov = e.covariance
            out.writerow([f"{e.header.stamp.sec + e.header.stamp.nanosec * 1e-9:.9f}", e.status,
                          *(repr(v) for v in (e.position.x, e.position.y, e.position.z,
                                              e.velocity.x, e.velocity.y, e.velocity.z)),
                          *(repr(math.sqrt(cov[i * 7])) for i in range(6)),
                          *(repr(float(v)) for v in e.crlb[:3]), e.num_foa_used, e.num_depth_used,
                          repr(float(e.normalized_innovation_squared))])


def _bag_topics_or_refuse(bag) -> dict:
    """bag_topics(bag), or ReplayInputError when it is no bag it can read."""
    try:
        return bag_topics(bag)
    except Exception as exc:     # BagReadError, or rosbags' own errors for what is not a bag
        raise ReplayInputError(f"cannot open bag {bag}: {exc}") from None


def play_at_rate(bag, rate: float, ros_args=(), topics=None, domain_id=None, match_timeout_s=10.0,
                 ack_timeout_s=30.0):
    """Publish the bag's messages and /clock at `rate` x real time (no lockstep, no recording).

    Waits up to match_timeout_s for a subscriber on the FOA topic (the estimator) first (none:
    ReplayError), and at the end up to ack_timeout_s in all for the subscribers to acknowledge
    every message: a reliable writer that is destroyed drops what a slow reader has not yet
    taken. Returns the number of messages published; raises ReplayInputError for a bag it cannot
    read or without FOAs, ReplayError when some were not acknowledged in time. (A reader that stalls for longer than its DDS lease, 20 s, is
    dropped from the graph, and with it what it had not taken.)"""
    import rclpy
    from rclpy.context import Context

    classes = {"foa_interfaces/msg/FoaMeasurement": FoaMeasurement, "foa_interfaces/msg/DepthReport": DepthReport,
               "sensor_msgs/msg/NavSatFix": NavSatFix,
               "geometry_msgs/msg/TwistWithCovarianceStamped": TwistWithCovarianceStamped}
    if not rate > 0:
        raise ReplayError("--rate must be > 0")
    available = _bag_topics_or_refuse(bag)
    foa_type = "foa_interfaces/msg/FoaMeasurement"
    if foa_type not in available.values():
        raise ReplayInputError(f"bag {bag} has no {foa_type} topic (it has: {sorted(available)})")
    context = Context()
    kwargs = {"domain_id": domain_id} if domain_id is not None else {}
    rclpy.init(context=context, args=["foa_replay", "--ros-args", *ros_args] if ros_args else None, **kwargs)
    try:
        node = rclpy.create_node("bag_player_rate", context=context)
        pubs = {t: node.create_publisher(classes[m], t, SENSOR_QOS) for t, m in available.items()
                if m in classes and (topics is None or t in topics)}
        clock = node.create_publisher(Clock, CLOCK_TOPIC, CLOCK_QOS)
        deadline = time.monotonic() + match_timeout_s
        while time.monotonic() < deadline and not all(p.get_subscription_count() > 0 for p in pubs.values()):
            time.sleep(0.05)
        unheard = [pubs[t].topic_name for t, m in available.items()
                   if t in pubs and m == foa_type and pubs[t].get_subscription_count() == 0]
        if unheard:
            raise ReplayError(f"no subscriber on {', '.join(unheard)} within {match_timeout_s:g} s (domain "
                              f"{context.get_domain_id()}): is the estimator running, on this domain?")
        first, wall0, played = None, time.monotonic(), 0
        for msg in read_messages(bag, topics=set(pubs)):
            first = msg.log_time_ns if first is None else first
            due = wall0 + (msg.log_time_ns - first) * 1e-9 / rate
            time.sleep(max(0.0, due - time.monotonic()))
            tick = Clock()
            ns_to_time(msg.log_time_ns, tick.clock)
            clock.publish(tick)
            pubs[msg.topic].publish(deserialize_message(msg.raw, pubs[msg.topic].msg_type))
            played += 1
        deadline, unacked = time.monotonic() + ack_timeout_s, []
        for p in (*pubs.values(), clock):      # one deadline for all of them
            left = max(0.0, deadline - time.monotonic())
            if p.get_subscription_count() > 0 and not p.wait_for_all_acked(Duration(seconds=left)):
                unacked.append(p.topic_name)
        node.destroy_node()
        if unacked:
            raise ReplayError(f"played {played} messages, but within {ack_timeout_s:g} s the subscribers "
                              f"did not acknowledge all of them on {', '.join(unacked)}")
        return played
    finally:
        rclpy.try_shutdown(context=context)
        context.destroy()

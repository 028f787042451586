"""Live view of a `foa run` or `foa replay` on a Foxglove WebSocket (the foxglove-sdk package).

The view only observes: it is handed every message the recorder writes (a run) or the replay
plays and receives, converts a few of them to Foxglove's well-known schemas and logs them on a
WebSocket server bound to 127.0.0.1. It creates no ROS participant, so it cannot change the
graph, the lockstep or what is recorded (tests/test_foxglove_view.py compares the bags).

Channels (frame "enu": the run's local tangent plane, x east, y north, z up):
  /foa/auv/estimate          foxglove.Odometry     estimate position + velocity, covariance blocks
  /foa/auv/estimate/ellipse  foxglove.SceneUpdate  horizontal 2-sigma covariance ellipse (line loop)
  /foa/auv/estimate/status   JSON                  status, reason, std, NIS, hypotheses, track id
  /foa/auv/truth             foxglove.Odometry     /sim/auv/ground_truth (when the run or bag has it)
  /foa/usv                   foxglove.Odometry     /sim/usv/ground_truth, else the GPS fix in enu
  /foa/usv/gps               foxglove.LocationFix  the USV's GPS fix (Map panel)
  /foa/planner/path          foxglove.SceneUpdate  the planned USV path (line strip)
  /foa/tracks                foxglove.SceneUpdate  estimate, truth and USV tracks so far (line strips)

A client that subscribes late gets the latest message of each channel at once (latched), so
the view of a finished run can still be opened while `--foxglove-hold` keeps the server up.
The layout foa_bringup/config/foxglove_layout.json arranges a 3D panel, a Map and the status.
"""

from __future__ import annotations

import json
import math
import threading
import time

DEFAULT_PORT = 8765
HOST = "127.0.0.1"
FRAME = "enu"
TRACK_POINTS = 5000          # newest points kept per track
ELLIPSE_POINTS = 48
SIGMA = 2.0

# Roles -> default ROS topic (a run passes the topics its nodes were configured with).
DEFAULT_TOPICS = {"estimate": "/auv/estimate", "auv_truth": "/sim/auv/ground_truth",
                  "usv_truth": "/sim/usv/ground_truth", "usv_gps": "/usv/gps/fix", "planned_path": "/planner/path"}

STATUS_SCHEMA = {
    "type": "object",
    "properties": {k: {"type": t} for k, t in (
        ("stamp", "number"), ("status", "string"), ("reason", "string"), ("method", "string"),
        ("x", "number"), ("y", "number"), ("z", "number"), ("vx", "number"), ("vy", "number"), ("vz", "number"),
        ("std_x", "number"), ("std_y", "number"), ("std_z", "number"), ("nis", "number"),
        ("num_foa_used", "integer"), ("hypotheses", "integer"), ("dominant_weight", "number"),
        ("track_id", "integer"))},
}


def _COVARIANCE_TYPES(fm):
    """NavSatFix.position_covariance_type (0..3) -> foxglove's enum, in the same order."""
    t = fm.LocationFixPositionCovarianceType
    return (t.Unknown, t.Approximated, t.DiagonalKnown, t.Known)


class LiveViewError(RuntimeError):
    """The live view cannot start (the port is taken, the SDK is missing)."""


def _stamp_ns(msg) -> int:
    stamp = msg.header.stamp
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def horizontal_ellipse(cx, cy, cov, sigma=SIGMA, points=ELLIPSE_POINTS):
    """[(x, y)] of the sigma-contour of the 2x2 covariance `cov` ([[xx, xy], [xy, yy]]) around
    (cx, cy), closed (first point repeated); [] if cov is not a finite positive semi-definite
    matrix."""
    import numpy as np

    cov = np.asarray(cov, dtype=float)
    if cov.shape != (2, 2) or not np.all(np.isfinite(cov)):
        return []
    values, vectors = np.linalg.eigh(0.5 * (cov + cov.T))
    if values[0] < -1e-9 * max(1.0, abs(values[1])):
        return []
    axes = vectors * (sigma * np.sqrt(np.clip(values, 0.0, None)))
    angles = np.linspace(0.0, 2.0 * math.pi, points + 1)
    ring = axes @ np.vstack([np.cos(angles), np.sin(angles)])
    return [(cx + float(ring[0, i]), cy + float(ring[1, i])) for i in range(points + 1)]


class LiveView:
    """A Foxglove WebSocket server on 127.0.0.1:`port` (0: a free port; see .port) with the
    channels above. observe(topic, msgtype, log_ns, msg) takes rosbags or rclpy messages."""

    def __init__(self, port: int = DEFAULT_PORT, topics: dict | None = None, datum=None, name="foa"):
        try:
            import foxglove
            from foxglove.channels import LocationFixChannel, OdometryChannel, SceneUpdateChannel
            from foxglove.websocket import ServerListener
        except ImportError as exc:      # pragma: no cover - environment problem
            raise LiveViewError(f"--foxglove needs the foxglove-sdk package ({exc}); run scripts/setup.sh") from None
        import foxglove.messages as fm

        self._fm = fm
        self.topics = dict(DEFAULT_TOPICS, **(topics or {}))
        self._role = {topic: role for role, topic in self.topics.items()}
        self.datum = list(datum) if datum is not None else None
        self._lock = threading.Lock()
        self._last = {}               # foxglove topic -> (channel, message, log_ns)
        self._subscribed = threading.Event()
        self._tracks = {"estimate": [], "truth": [], "usv": []}
        self._have_usv_truth = False
        self.failed = ""
        self.context = foxglove.Context()
        ctx = self.context
        self.channels = {
            "/foa/auv/estimate": OdometryChannel("/foa/auv/estimate", context=ctx),
            "/foa/auv/estimate/ellipse": SceneUpdateChannel("/foa/auv/estimate/ellipse", context=ctx),
            "/foa/auv/estimate/status": foxglove.Channel(
                "/foa/auv/estimate/status", context=ctx, message_encoding="json",
                schema=foxglove.Schema(name="foa.EstimateStatus", encoding="jsonschema",
                                       data=json.dumps(STATUS_SCHEMA).encode())),
            "/foa/auv/truth": OdometryChannel("/foa/auv/truth", context=ctx),
            "/foa/usv": OdometryChannel("/foa/usv", context=ctx),
            "/foa/usv/gps": LocationFixChannel("/foa/usv/gps", context=ctx),
            "/foa/planner/path": SceneUpdateChannel("/foa/planner/path", context=ctx),
            "/foa/tracks": SceneUpdateChannel("/foa/tracks", context=ctx),
        }
        view = self

        class _Listener(ServerListener):
            def on_subscribe(self, client, channel):
                view._subscribed.set()
                with view._lock:
                    last = view._last.get(channel.topic)
                if last is not None:          # latched: the newest message at once
                    last[0].log(last[1], log_time=last[2])

        try:
            self.server = foxglove.start_server(name=name, host=HOST, port=int(port), context=ctx,
                                                server_listener=_Listener())
        except RuntimeError as exc:
            raise LiveViewError(f"--foxglove-port {port}: cannot serve there ({exc})") from None
        self.port = self.server.port

    def set_topics(self, topics: dict) -> None:
        """Roles -> ROS topics (e.g. the names a replay's estimator resolved, remaps applied)."""
        self.topics.update(topics)
        self._role = {topic: role for role, topic in self.topics.items()}

    @property
    def url(self) -> str:
        return f"ws://{HOST}:{self.port}"

    # ---- conversion -------------------------------------------------------------------------
    def _log(self, topic, message, log_ns):
        channel = self.channels[topic]
        with self._lock:
            self._last[topic] = (channel, message, log_ns)
        channel.log(message, log_time=log_ns)

    def _time(self, ns):
        return self._fm.Timestamp(ns // 1_000_000_000, ns % 1_000_000_000)

    def _odometry(self, ns, position, orientation=None, velocity=(0.0, 0.0, 0.0), pose_cov=None, vel_cov=None,
                  body="base_link"):
        fm = self._fm
        q = orientation or (0.0, 0.0, 0.0, 1.0)
        return fm.Odometry(
            timestamp=self._time(ns), frame_id=FRAME, body_frame_id=body,
            pose=fm.Pose(position=fm.Vector3(x=position[0], y=position[1], z=position[2]),
                         orientation=fm.Quaternion(x=q[0], y=q[1], z=q[2], w=q[3])),
            linear_velocity=fm.Vector3(x=velocity[0], y=velocity[1], z=velocity[2]),
            angular_velocity=fm.Vector3(),
            pose_covariance=list(pose_cov) if pose_cov is not None else [0.0] * 36,
            velocity_covariance=list(vel_cov) if vel_cov is not None else [0.0] * 36)

    def _line(self, kind, points, z, color, thickness=2.0):
        fm = self._fm
        return fm.LinePrimitive(type=kind, pose=fm.Pose(position=fm.Vector3(), orientation=fm.Quaternion(w=1.0)),
                                thickness=thickness, scale_invariant=True,
                                points=[fm.Point3(x=x, y=y, z=z if zz is None else zz) for x, y, zz in points],
                                color=fm.Color(r=color[0], g=color[1], b=color[2], a=color[3]))

    def _entity(self, ns, entity_id, lines):
        return self._fm.SceneEntity(timestamp=self._time(ns), frame_id=FRAME, id=entity_id, lines=lines)

    def _track(self, name, ns, x, y, z):
        track = self._tracks[name]
        track.append((x, y, z))
        del track[:-TRACK_POINTS]

    def _publish_tracks(self, ns):
        fm = self._fm
        colors = {"estimate": (0.1, 0.4, 1.0, 1.0), "truth": (0.1, 0.8, 0.2, 1.0), "usv": (1.0, 0.5, 0.0, 1.0)}
        entities = [self._entity(ns, f"{name}_track", [self._line(fm.LinePrimitiveLineType.LineStrip, pts, 0.0,
                                                                  colors[name])])
                    for name, pts in self._tracks.items() if len(pts) >= 2]
        if entities:
            self._log("/foa/tracks", fm.SceneUpdate(entities=entities), ns)

    def _on_estimate(self, ns, msg):
        fm = self._fm
        cov = [float(v) for v in msg.covariance]
        p, v = msg.position, msg.velocity
        known = cov[0] >= 0.0 and all(math.isfinite(c) for c in cov) and all(
            math.isfinite(c) for c in (p.x, p.y, p.z, v.x, v.y, v.z))
        names = {0: "initializing", 1: "tracking", 2: "degraded", 3: "lost"}
        std = [math.sqrt(cov[i * 7]) if known and cov[i * 7] >= 0 else float("nan") for i in range(3)]
        status = {"stamp": ns * 1e-9, "status": names.get(int(msg.status), str(msg.status)), "reason": str(msg.reason),
                  "method": str(msg.method), "x": p.x, "y": p.y, "z": p.z, "vx": v.x, "vy": v.y, "vz": v.z,
                  "std_x": std[0], "std_y": std[1], "std_z": std[2],
                  "nis": float(msg.normalized_innovation_squared), "num_foa_used": int(msg.num_foa_used),
                  "hypotheses": int(getattr(msg, "hypotheses", 1)),
                  "dominant_weight": float(getattr(msg, "dominant_weight", 1.0)),
                  "track_id": int(getattr(msg, "track_id", 0))}
        self._log("/foa/auv/estimate/status",
                  {k: (None if isinstance(val, float) and not math.isfinite(val) else val)
                   for k, val in status.items()}, ns)
        if not known:
            return
        pose_cov = [0.0] * 36
        vel_cov = [0.0] * 36
        for i in range(3):
            for j in range(3):
                pose_cov[i * 6 + j] = cov[i * 6 + j]
                vel_cov[i * 6 + j] = cov[(i + 3) * 6 + j + 3]
        self._log("/foa/auv/estimate", self._odometry(ns, (p.x, p.y, p.z), velocity=(v.x, v.y, v.z),
                                                      pose_cov=pose_cov, vel_cov=vel_cov, body="auv_estimate"), ns)
        ring = horizontal_ellipse(p.x, p.y, [[cov[0], cov[1]], [cov[6], cov[7]]])
        if ring:
            line = self._line(fm.LinePrimitiveLineType.LineLoop, [(x, y, None) for x, y in ring], p.z,
                              (0.1, 0.4, 1.0, 1.0))
            self._log("/foa/auv/estimate/ellipse", fm.SceneUpdate(entities=[
                self._entity(ns, "estimate_ellipse_2sigma", [line])]), ns)
        self._track("estimate", ns, p.x, p.y, p.z)
        self._publish_tracks(ns)

    def _on_odometry(self, ns, msg, role):
        pose, twist = msg.pose.pose, msg.twist.twist
        p, q, v = pose.position, pose.orientation, twist.linear
        odo = self._odometry(ns, (p.x, p.y, p.z), (q.x, q.y, q.z, q.w), (v.x, v.y, v.z),
                             body="auv" if role == "auv_truth" else "usv")
        if role == "auv_truth":
            self._log("/foa/auv/truth", odo, ns)
            self._track("truth", ns, p.x, p.y, p.z)
        else:
            self._have_usv_truth = True
            self._log("/foa/usv", odo, ns)
            self._track("usv", ns, p.x, p.y, p.z)
        self._publish_tracks(ns)

    def _on_fix(self, ns, msg):
        fm = self._fm
        if not all(math.isfinite(v) for v in (msg.latitude, msg.longitude, msg.altitude)):
            return
        self._log("/foa/usv/gps", fm.LocationFix(
            timestamp=self._time(ns), frame_id="usv_gps", latitude=msg.latitude, longitude=msg.longitude,
            altitude=msg.altitude, position_covariance=[float(c) for c in msg.position_covariance],
            position_covariance_type=_COVARIANCE_TYPES(fm)[min(max(int(msg.position_covariance_type), 0), 3)]), ns)
        if not self._have_usv_truth and self.datum is not None and msg.status.status >= 0:
            import pymap3d

            e, n, u = pymap3d.geodetic2enu(msg.latitude, msg.longitude, msg.altitude, *self.datum)
            self._log("/foa/usv", self._odometry(ns, (float(e), float(n), float(u)), body="usv"), ns)
            self._track("usv", ns, float(e), float(n), float(u))
            self._publish_tracks(ns)

    def _on_path(self, ns, msg):
        fm = self._fm
        points = [(ps.pose.position.x, ps.pose.position.y, ps.pose.position.z) for ps in msg.poses]
        entities = [self._entity(ns, "planned_path", [self._line(fm.LinePrimitiveLineType.LineStrip, points, 0.0,
                                                                 (1.0, 0.2, 0.8, 1.0), thickness=3.0)])] \
            if len(points) >= 2 else []
        deletions = [] if entities else [fm.SceneEntityDeletion(timestamp=self._time(ns), id="planned_path",
                                                                type=fm.SceneEntityDeletionType.MatchingId)]
        self._log("/foa/planner/path", fm.SceneUpdate(deletions=deletions, entities=entities), ns)

    def observe(self, topic, msgtype, log_ns, msg) -> None:
        """Show one recorded / replayed message (ignored unless its topic has a role). Never
        raises: a failure disables the view (said once in .failed) and the run goes on."""
        role = self._role.get(topic)
        if role is None or self.failed:
            return
        try:
            ns = _stamp_ns(msg) if hasattr(msg, "header") else int(log_ns)
            if role == "estimate":
                self._on_estimate(ns, msg)
            elif role in ("auv_truth", "usv_truth"):
                self._on_odometry(ns, msg, role)
            elif role == "usv_gps":
                self._on_fix(ns, msg)
            elif role == "planned_path":
                self._on_path(ns, msg)
        except Exception as exc:          # the view must never stop a run
            import sys

            self.failed = f"{type(exc).__name__}: {exc}"
            print(f"live view disabled ({topic}: {self.failed}); the run goes on", file=sys.stderr)

    # ---- life cycle -------------------------------------------------------------------------
    def wait_for_client(self, seconds: float) -> bool:
        """Wait up to `seconds` for a client's first subscription; True if one came."""
        return self._subscribed.wait(timeout=max(0.0, seconds)) if seconds > 0 else self._subscribed.is_set()

    def hold(self, seconds: float, say=print) -> None:
        """Keep serving for `seconds` (inf: until Ctrl-C); Ctrl-C ends the hold early."""
        if not seconds > 0:
            return
        deadline = time.monotonic() + seconds
        try:
            say(f"live view: holding {self.url} " + ("until Ctrl-C" if math.isinf(seconds) else
                                                     f"for {seconds:g} s (Ctrl-C ends it)"))
            while time.monotonic() < deadline:
                time.sleep(min(0.2, max(0.0, deadline - time.monotonic())))
        except KeyboardInterrupt:
            pass

    def close(self) -> None:
        try:
            self.server.stop()
        except Exception:
            pass

    def tee(self, writer):
        """A writer for the recorder that writes to `writer` and shows what it writes."""
        return _TeeWriter(writer, self)


class _TeeWriter:
    """BagWriter stand-in for the recorder: every write goes to the bag first, then to the view."""

    def __init__(self, writer, view: LiveView):
        self._writer = writer
        self._view = view
        self.store = writer.store

    def write(self, topic, msgtype, log_ns, obj):
        self._writer.write(topic, msgtype, log_ns, obj)
        self._view.observe(topic, msgtype, log_ns, obj)

    def __getattr__(self, name):
        return getattr(self._writer, name)


def run_topics(params: dict) -> dict:
    """The view's roles -> ROS topics of a run with node parameters `params`
    (runconfig.node_parameters), defaults from the nodes' PARAMS tables."""
    from auv_sim.node import PARAMS as AUV
    from foa_estimator.node import PARAMS as EST
    from foa_planner.node import PARAMS as PLAN
    from usv_sim.node import PARAMS as USV

    def value(specs, node, name):
        return params.get(node, {}).get(name, next(p.default for p in specs if p.name == name))

    return {"estimate": value(EST, "estimator", "estimate_topic"),
            "auv_truth": value(AUV, "auv_sim", "ground_truth_topic"),
            "usv_truth": value(USV, "usv_sim", "ground_truth_topic"),
            "usv_gps": value(USV, "usv_sim", "gps_fix_topic"),
            "planned_path": value(PLAN, "planner", "path_topic")}

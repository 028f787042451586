"""The closed loop as a ROS graph (in one process, or every node its own OS process) and as
the fast path (the same nodes on a DirectBus: no DDS, no executor), with the recorder.

All three run the same node classes with the same parameters (runconfig.node_parameters), so
for one (config, seed) they record the same messages (tests/test_run_command.py,
tests/test_fast_path.py); only PlannerStatus.solve_time, a wall-clock measurement, differs
between runs.

Each run joins a DDS domain of its own (foa_common.isolation.lease_domain, or the domain_id
given) and a StrangerGuard checks, before tick 0 and at every step, that every publisher on the
run's subscribed topics is one of the run's own nodes; a stranger stops the run (StrangerError).
Child processes get a parent-death signal, so a killed `foa run --processes` leaves no orphans.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from dataclasses import dataclass, field

from foa_bringup import runconfig
from foa_bringup.recorder import RecorderNode
from foa_common.node_main import COUNTERS_DIR_ENV, node_counters

EXECUTABLES = {"sim_clock": "sim_clock_node", "auv_sim": "auv_sim_node", "usv_sim": "usv_sim_node",
               "estimator": "estimator_node", "planner": "planner_node"}


# The node processes of `foa run --processes`, in the order they are started.
PROCESS_ORDER = ("sim_clock", "auv_sim", "usv_sim", "estimator", "planner")
OWN_NODE_NAMES = ("sim_clock", "auv_sim", "usv_sim", "estimator", "planner", "recorder")
GUARD_PERIOD_S = 0.25


class RunError(RuntimeError):
    pass


class StrangerError(RunError):
    """Something this run did not start publishes on one of its topics. started: whether the
    run had begun (False: refused before any node of the run existed)."""

    def __init__(self, message, started=True):
        super().__init__(message)
        self.started = started


def _die_with_parent(parent_pid: int):
    """preexec_fn of a child: SIGTERM when the parent dies (Linux prctl PR_SET_PDEATHSIG)."""
    def setup():
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGTERM, 0, 0, 0)        # PR_SET_PDEATHSIG = 1
        if os.getppid() != parent_pid:                 # the parent died before prctl took effect
            os.kill(os.getpid(), signal.SIGTERM)
    return setup


@dataclass
class RunOutcome:
    messages: list                    # (topic, log_time_ns, rosbags object), in recording order
    steps_done: int
    wall_time: float
    sim_time: float
    interrupted: bool = False
    lost: dict = field(default_factory=dict)
    received: dict = field(default_factory=dict)
    counters: dict = field(default_factory=dict)
    domain_id: int | None = None


class _StopRequest:
    """SIGINT and SIGTERM set `requested` (in the main thread; elsewhere nothing changes)."""

    def __init__(self):
        import threading

        self.requested = False
        self._previous = {}
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._previous[sig] = signal.signal(sig, self._handle)

    def _handle(self, signum, frame):
        self.requested = True

    def restore(self):
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous = {}


def _node_classes():
    from auv_sim.node import AuvSimNode
    from foa_estimator.node import EstimatorNode
    from foa_planner.node import PlannerNode
    from usv_sim.node import UsvSimNode

    return {"auv_sim": AuvSimNode, "usv_sim": UsvSimNode, "estimator": EstimatorNode, "planner": PlannerNode}


def recorded_topics(params: dict) -> dict:
    """{topic: message class}: every lockstep output of the four nodes (the contract's topics,
    plus the estimate's Odometry and Path and the planned Path)."""
    from geometry_msgs.msg import Twist, TwistWithCovarianceStamped
    from nav_msgs.msg import Odometry, Path
    from sensor_msgs.msg import NavSatFix

    from auv_sim.node import PARAMS as AUV
    from foa_estimator.node import PARAMS as EST
    from foa_interfaces.msg import AuvStateEstimate, DepthReport, FoaMeasurement, PlannerStatus
    from foa_planner.node import PARAMS as PLAN
    from usv_sim.node import PARAMS as USV

    def value(specs, node, name):
        return params[node].get(name, next(p.default for p in specs if p.name == name))

    spec = [
        ("auv_sim", AUV, {"ground_truth_topic": Odometry, "depth_topic": DepthReport}),
        ("usv_sim", USV, {"gps_fix_topic": NavSatFix, "gps_vel_topic": TwistWithCovarianceStamped,
                          "ground_truth_topic": Odometry, "foa_topic": FoaMeasurement}),
        ("estimator", EST, {"estimate_topic": AuvStateEstimate, "odometry_topic": Odometry, "path_topic": Path}),
        ("planner", PLAN, {"cmd_vel_topic": Twist, "status_topic": PlannerStatus, "path_topic": Path}),
    ]
    return {value(specs, node, name): cls for node, specs, names in spec for name, cls in names.items()}


def overrides(values: dict):
    """rclpy parameter_overrides for a node built in this process."""
    from rclpy.parameter import Parameter

    return [Parameter(k, value=v) for k, v in values.items()]


def ros_args(values: dict):
    """--ros-args -p NAME:=VALUE ... for a node's parameters (as `ros2 run` takes them)."""
    args = ["--ros-args"]
    for key, value in values.items():
        if isinstance(value, bool):
            text = "true" if value else "false"
        elif isinstance(value, list):
            text = "[" + ",".join(f"'{v}'" if isinstance(v, str) else repr(v) for v in value) + "]"
        else:
            text = value if isinstance(value, str) else repr(value)
        args += ["-p", f"{key}:={text}"]
    return args


def _progress(total, enabled):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="step", desc="foa run", leave=False)


def _finish(outcome: RunOutcome, recorder, nodes, context) -> None:
    """Move what the recorder and the nodes hold into the outcome; destroy nodes and context."""
    import rclpy

    if recorder is not None:
        outcome.messages = recorder.messages
        outcome.steps_done = recorder.lockstep.steps_done
        outcome.lost = dict(recorder.lost)
        outcome.received = dict(recorder.received)
    for node in nodes:
        # A node's whole count where it keeps more than its own dict (the estimator's GPS
        # association and tracker: FOAs dropped without GPS nearby, modes merged, ...), as its
        # /diagnostics publishes it.
        counters = node_counters(node)
        if counters is not None:
            outcome.counters[node.get_name()] = counters
        node.destroy_node()
    rclpy.try_shutdown(context=context)
    context.destroy()


def _left_counters(folder, names) -> dict:
    """{node name: counters} that the node processes `names` left in `folder` when they ended
    (NAME.yaml, foa_common.node_main), in that order; a node killed before it could write
    leaves none."""
    import pathlib

    import yaml

    found = {}
    for name in names:
        path = pathlib.Path(folder) / f"{name}.yaml"
        counters = yaml.safe_load(path.read_text()) if path.exists() else None
        if isinstance(counters, dict):
            found[name] = {str(k): int(v) for k, v in counters.items()}
    return found


def run_graph(cfg: dict, writer=None, processes=False, progress=False, domain_id=None, timeout_s=60.0,
              keep=True) -> RunOutcome:
    """Run the closed loop on DDS: every node in one executor (default), or each node as its
    own OS process started like `ros2 run` (processes=True) with the recorder here. Ctrl-C
    stops the run; the outcome says interrupted and holds what was recorded. domain_id: the
    DDS domain (default: a private one, leased for the run); a stranger raises StrangerError."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from foa_common.clock_node import SimClockNode
    from foa_common.isolation import StrangerGuard, lease_domain

    params = runconfig.node_parameters(cfg)
    steps = runconfig.steps(cfg)
    period_ns = round(cfg["run"]["step_period"] * 1e9)
    context = Context()
    # Ctrl-C / SIGTERM only set a flag that the loop below checks between spins: the run
    # stops at a step boundary, never inside a node's callback, and the bag is closed after.
    # (rclpy's own handler shuts down its default context, not this one.)
    lease = lease_domain() if domain_id is None else None
    domain_id = lease.domain_id if lease is not None else domain_id
    stop = _StopRequest()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO, domain_id=domain_id)
    children, nodes, executor, counters_dir = [], [], None, None
    outcome = RunOutcome([], 0, 0.0, 0.0, domain_id=domain_id)
    bar = _progress(steps + 1, progress)
    start = time.monotonic()
    try:
        recorder = RecorderNode(recorded_topics(params), ["auv_sim", "usv_sim", "estimator", "planner"], period_ns,
                                writer=writer, keep=keep, context=context)
        nodes.append(recorder)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(recorder)
        # Before anything else starts: the domain must hold nobody but us.
        guard = StrangerGuard([recorder], OWN_NODE_NAMES, shared_participant=not processes, domain_id=domain_id)
        stranger = guard.preflight(executor)
        if stranger:
            raise StrangerError(f"{stranger} (DDS domain {domain_id}); nothing was run", started=False)
        if processes:
            import tempfile

            # (each node process leaves its counters there when it ends: foa_common.node_main)
            counters_dir = tempfile.TemporaryDirectory(prefix="foa_counters_")
            env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), **{COUNTERS_DIR_ENV: counters_dir.name})
            for name in PROCESS_ORDER:
                children.append(subprocess.Popen([EXECUTABLES[name], *ros_args(params[name])], env=env,
                                                 stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                                 start_new_session=True,
                                                 preexec_fn=_die_with_parent(os.getpid())))
            clock = None
        else:
            clock = SimClockNode(context=context, parameter_overrides=overrides(params["sim_clock"]))
            nodes.append(clock)
            for name, cls in _node_classes().items():
                nodes.append(cls(context=context, parameter_overrides=overrides(params[name])))
        for node in nodes[1:]:
            executor.add_node(node)
        guard.watch(nodes)
        last_progress = last_guard = time.monotonic()
        done = -1
        while recorder.lockstep.steps_done < steps + 1:
            now = time.monotonic()
            if recorder.lockstep.steps_done != done or now - last_guard > GUARD_PERIOD_S:
                last_guard = now
                stranger = guard.check()
                if stranger:
                    raise StrangerError(f"{stranger} (DDS domain {domain_id}); run stopped at step "
                                        f"{recorder.lockstep.steps_done}")
            if stop.requested:
                outcome.interrupted = True
                break
            if clock is not None and clock.failed:
                raise RunError(f"simulation failed: {clock.failed}")
            dead = [c for c in children if c.poll() is not None]
            if dead:
                out = dead[0].communicate()[0]
                raise RunError(f"{dead[0].args[0]} exited with {dead[0].returncode} at step "
                               f"{recorder.lockstep.steps_done}:\n{out[-3000:]}")
            executor.spin_once(timeout_sec=0.05)
            if recorder.lockstep.steps_done != done:
                if bar is not None:
                    bar.update(recorder.lockstep.steps_done - max(done, 0))
                done = recorder.lockstep.steps_done
                last_progress = time.monotonic()
            elif time.monotonic() - last_progress > timeout_s:
                raise RunError(f"run stalled at step {done} (no progress for {timeout_s} s)")
    except (KeyboardInterrupt, ExternalShutdownException):
        outcome.interrupted = True
    finally:
        stop.restore()
        if bar is not None:
            bar.close()
        outcome.wall_time = time.monotonic() - start
        for child in children:
            if child.poll() is None:
                os.killpg(child.pid, signal.SIGINT)
        for child in children:
            try:
                child.communicate(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(child.pid, signal.SIGKILL)
                child.communicate()
        if executor is not None:
            executor.shutdown()
        _finish(outcome, nodes[0] if nodes else None, nodes, context)
        if counters_dir is not None:
            outcome.counters.update(_left_counters(counters_dir.name, PROCESS_ORDER[:len(children)]))
            counters_dir.cleanup()
        if lease is not None:
            lease.release()
    outcome.sim_time = max(outcome.steps_done - 1, 0) * cfg["run"]["step_period"]
    return outcome


def run_direct(cfg: dict, writer=None, progress=False, keep=True, domain_id=None) -> RunOutcome:
    """The fast path: the same nodes and recorder on a DirectBus, ticked in dependency order.
    The nodes talk through the bus only; their context still joins a DDS domain (a private
    one unless domain_id is given), so nothing they create reaches another graph."""
    import rclpy
    from rclpy.context import Context

    from foa_common.isolation import lease_domain
    from foa_common.lockstep import DirectBus

    params = runconfig.node_parameters(cfg)
    steps = runconfig.steps(cfg)
    period_ns = round(cfg["run"]["step_period"] * 1e9)
    from rclpy.signals import SignalHandlerOptions

    lease = lease_domain() if domain_id is None else None
    domain_id = lease.domain_id if lease is not None else domain_id
    context = Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO, domain_id=domain_id)
    bus = DirectBus()
    nodes = []
    outcome = RunOutcome([], 0, 0.0, 0.0, domain_id=domain_id)
    bar = _progress(steps + 1, progress)
    start = time.monotonic()
    try:
        for name, cls in _node_classes().items():
            nodes.append(cls(bus=bus, context=context, parameter_overrides=overrides(params[name])))
        recorder = RecorderNode(recorded_topics(params), ["auv_sim", "usv_sim", "estimator", "planner"], period_ns,
                                writer=writer, keep=keep, bus=bus, context=context)
        nodes.append(recorder)
        for step in range(steps + 1):
            bus.tick(step, step * period_ns)
            if bar is not None:
                bar.update(1)
    except KeyboardInterrupt:
        outcome.interrupted = True
    finally:
        if bar is not None:
            bar.close()
        outcome.wall_time = time.monotonic() - start
        _finish(outcome, nodes[-1] if len(nodes) == 5 else None, nodes, context)
        if lease is not None:
            lease.release()
    outcome.sim_time = max(outcome.steps_done - 1, 0) * cfg["run"]["step_period"]
    return outcome

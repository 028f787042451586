"""The `foa` command: the user's entry point to the stack (`ros2 run foa_bringup foa ...`).

  foa run       one closed-loop run (both sims, estimator, planner, clock, recorder) into a run folder
  foa replay    a recorded bag into the estimator
  foa info      what a bag holds: topics, types, counts, duration, run config, seed
  foa repair    rewrite a bag whose recorder was killed into a complete one

and what other packages add through the `foa.commands` and `foa.post_run` entry points
(foa_bringup.plugins); foa_analysis adds

  foa metrics   metrics of any bag with ground truth
  foa plot      redraw the figures of a run folder or a sweep folder
  foa sweep     the paper's study: Monte Carlo over cases x trajectories, and the factor sweeps
  foa report    docs/results.md from a finished sweep

and, after every `foa run`, the run's metrics (metrics.yaml, the summary) and figures.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import sys


class BadInput(Exception):
    """Input the command refuses: exit 2, one line naming the input and the reason."""


class _Parser(argparse.ArgumentParser):
    """argparse, with a usage error on one line (exit 2) instead of usage text + error."""

    def error(self, message):
        self.exit(2, f"{self.prog}: {message} (see {self.prog} --help)\n")


# ---- output folders: created once the input is checked, removed again if refused -------------
def _make_out(path, what="--out") -> bool:
    """Create folder `path` (and parents); True if this call created it. BadInput if it cannot
    be created or written (read-only file system, a file in the way, no permission)."""
    import pathlib

    path = pathlib.Path(path)
    existed = path.is_dir()
    if path.exists() and not existed:
        raise BadInput(f"{what} {path}: exists and is not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / ".foa_write_check"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        if not existed:
            _remove_if_empty(path)
        raise BadInput(f"{what} {path}: cannot write there ({exc.strerror or exc})") from None
    return not existed


def _remove_if_empty(path) -> None:
    try:
        os.rmdir(path)
    except OSError:
        pass


def _remove_created(path, created: bool) -> None:
    """Remove a folder this command created, with whatever it holds (a refused command)."""
    import shutil

    if created:
        shutil.rmtree(path, ignore_errors=True)


# ---- ROS options: one -p grammar (NODE.PARAM=VALUE, := the same), checked ------------------
REPLAY_WIRING = ("lockstep", "lockstep_upstream", "step_period")


def _add_ros_options(parser):
    parser.add_argument("--params-file", action="append", metavar="FILE",
                        help="estimator parameters file (ROS 2 params YAML: estimator: or /**: ros__parameters:); "
                             "repeatable")
    parser.add_argument("-p", "--param", action="append", metavar="estimator.NAME=VALUE",
                        help="one estimator parameter (estimator.NAME:=VALUE means the same); repeatable")
    parser.add_argument("-r", "--remap", action="append", metavar="FROM:=TO",
                        help="topic remapping, as with --ros-args -r; repeatable")


def add_domain_option(parser):
    parser.add_argument("--domain-id", type=int, metavar="N",
                        help="DDS domain id to use (default: a free one of its own, whatever ROS_DOMAIN_ID says)")


def domain_lease(args, command):
    """The DDS domain of this command: --domain-id N, else a free one of its own; held (a
    lock file) until released, so that no other foa command takes it meanwhile."""
    from foa_common.isolation import lease_domain

    lease = lease_domain(args.domain_id)
    print(f"foa {command}: DDS domain {lease.domain_id} "
          f"({'chosen with --domain-id' if args.domain_id is not None else 'private, chosen free'})", flush=True)
    return lease


def _add_live_options(parser):
    parser.add_argument("--foxglove", action="store_true",
                        help="serve a live view on a Foxglove WebSocket on 127.0.0.1 (estimate, 2-sigma ellipse, "
                             "truth, USV, planned path; layout: foa_bringup/config/foxglove_layout.json). "
                             "It only observes: what is recorded is the same without it")
    parser.add_argument("--foxglove-port", type=int, default=8765, metavar="PORT",
                        help="port of the live view (default 8765; 0: a free one, printed)")
    parser.add_argument("--foxglove-wait", type=float, default=0.0, metavar="S",
                        help="wait up to S seconds for a Foxglove client before the first step (default 0)")
    parser.add_argument("--foxglove-hold", type=float, default=0.0, metavar="S",
                        help="keep serving S seconds after the end (inf: until Ctrl-C; default 0); a client "
                             "connecting late gets the latest message of every channel")


def _start_view(args, command, topics=None, datum=None):
    """The live view of this command (None without --foxglove); BadInput if it cannot serve."""
    import math

    if not args.foxglove:
        return None
    if not 0 <= args.foxglove_port <= 65535:
        raise BadInput(f"--foxglove-port {args.foxglove_port}: must be 0..65535")
    if not (math.isfinite(args.foxglove_wait) and args.foxglove_wait >= 0):
        raise BadInput(f"--foxglove-wait {args.foxglove_wait}: must be a finite number of seconds >= 0")
    if not args.foxglove_hold >= 0:
        raise BadInput(f"--foxglove-hold {args.foxglove_hold}: must be >= 0 seconds (or inf)")
    from foa_bringup.live_view import LiveView, LiveViewError

    if datum is not None and len(datum) != 3:
        datum = None          # the estimator takes its first GPS fix: the view shows the USV from truth only
    try:
        view = LiveView(args.foxglove_port, topics=topics, datum=datum, name=f"foa {command}")
    except LiveViewError as exc:
        raise BadInput(str(exc)) from None
    print(f"foa {command}: live view on {view.url} (Foxglove: Open connection > Foxglove WebSocket; "
          f"port {view.port})", flush=True)
    if args.foxglove_wait > 0:
        print(f"foa {command}: waiting up to {args.foxglove_wait:g} s for a Foxglove client", flush=True)
        if not view.wait_for_client(args.foxglove_wait):
            print(f"foa {command}: no client yet; starting anyway", flush=True)
    return view


def _with_view(args, command, body, topics=None, datum=None) -> int:
    """body(view) -> exit code, with the live view of this command (view None without
    --foxglove): started before, then after the body's verdict --foxglove-hold (not after
    Ctrl-C), and the server stopped whatever happens."""
    view = _start_view(args, command, topics=topics, datum=datum)
    if view is None:
        return body(None)
    try:
        rc = body(view)
        if view.failed:
            print(f"live view: was disabled ({view.failed})", file=sys.stderr)
        elif rc != 130:
            view.hold(args.foxglove_hold, say=lambda text: print(text, flush=True))
        return rc
    finally:
        view.close()


def _params_file_values(path) -> dict:
    """The estimator's parameters in a ROS 2 params file ('/**' first, then 'estimator')."""
    import yaml

    try:
        with open(path, encoding="utf-8") as fh:
            data = yaml.safe_load(fh)
    except OSError as exc:
        raise BadInput(f"--params-file {path}: cannot read it ({exc.strerror or exc})") from None
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise BadInput(f"--params-file {path}: not valid YAML ({str(exc).splitlines()[0]})") from None
    if not isinstance(data, dict):
        raise BadInput(f"--params-file {path}: expected 'estimator: ros__parameters: {{NAME: VALUE}}'")
    values, found = {}, False
    for key in ("/**", "**", "estimator", "/estimator"):
        section = data.get(key)
        if section is None:
            continue
        if not isinstance(section, dict) or not isinstance(section.get("ros__parameters"), dict):
            raise BadInput(f"--params-file {path}: section {key!r} has no 'ros__parameters' mapping")
        values.update(section["ros__parameters"])
        found = True
    if not found:
        raise BadInput(f"--params-file {path}: no section for the estimator (has: {sorted(map(str, data))}; "
                       "expected 'estimator:' or '/**:')")
    # ROS's own (use_sim_time, qos_overrides: what a '/**:' section usually holds) are for the
    # nodes a live launch starts; the replay sets the estimator's clock and QoS itself.
    from foa_common.params import is_ros_parameter

    return {name: value for name, value in values.items() if not is_ros_parameter(str(name))}


def _bag_estimator_params(bag) -> dict:
    """The estimator parameters of the `foa run` that recorded `bag` (from its run config in
    the MCAP metadata record or metadata.yaml), so that a replay reproduces the run's
    estimates; {} for other bags."""
    import yaml

    from foa_bringup import runconfig
    from foa_bringup.bags import bag_custom_data

    try:
        text = bag_custom_data(bag).get("foa_run_config")
    except Exception:          # an unreadable bag: replay says why when it opens it
        return {}
    if not text:
        return {}
    params = runconfig.node_parameters(yaml.safe_load(text))["estimator"]
    for wiring in REPLAY_WIRING:
        params.pop(wiring, None)
    return params


def _replay_parameters(args):
    """({name: value} for the estimator, the part from the bag): the bag's run config, then
    --params-file, then -p; every name and value checked against the estimator's table."""
    from foa_bringup import runconfig
    from foa_common.params import ParameterError, check_values

    values = {}
    from_bag = {} if args.no_bag_params else _bag_estimator_params(args.bag)
    values.update(from_bag)
    user = {}
    for path in args.params_file or []:
        user.update(_params_file_values(path))
    for item in args.param or []:
        key = item.split("=", 1)[0].rstrip(":")
        if "=" in item and "." not in key:
            raise BadInput(f"-p {item!r}: expected estimator.NAME=VALUE (e.g. estimator.{key}=...)")
        try:
            section, name, text = runconfig.split_item(item)
        except runconfig.ConfigError as exc:
            raise BadInput(f"{exc}".replace("SECTION.NAME=VALUE (e.g. run.seed=3, auv_sim.start_depth=150)",
                                            "estimator.NAME=VALUE (e.g. estimator.window_size=10)")) from None
        if section != "estimator":
            raise BadInput(f"-p {item!r}: foa replay runs the estimator only: estimator.NAME=VALUE")
        user[name] = runconfig.parse_value(text)
    wiring = sorted(set(user) & set(REPLAY_WIRING))
    if wiring:
        raise BadInput(f"estimator parameters {wiring} are set by foa replay (the lockstep wiring)")
    values.update(user)
    try:
        checked = check_values(runconfig.param_table("estimator"), values, "estimator.")
        runconfig.cross_check("estimator", checked)
        return checked, from_bag
    except ParameterError as exc:
        raise BadInput(str(exc)) from None


def _remap_args(args) -> list:
    """--ros-args -r FROM:=TO pairs, each checked by rcl's own argument parser."""
    import rclpy
    from rclpy.context import Context

    out = []
    for item in args.remap or []:
        src, sep, dst = item.partition(":=")
        if not sep or not src or not dst:
            raise BadInput(f"-r {item!r}: expected FROM:=TO (e.g. -r /usv/acoustic/foa:=/my/foa)")
        context = Context()
        saved = os.dup(2)
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 2)           # rcl logs its own parse error there: the reason comes below
        try:
            rclpy.init(args=["foa", "--ros-args", "-r", item], context=context)
        except Exception:
            raise BadInput(f"-r {item!r}: not a valid remapping rule (rcl cannot parse it: FROM and TO must "
                           "be valid topic names)") from None
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            os.close(devnull)
            rclpy.try_shutdown(context=context)
            context.destroy()
        out += ["-r", item]
    return out


def _verdict(estimates: int, first_time: float, status_counts: dict) -> str:
    first = f", first at {first_time:.1f} s" if estimates else ""
    counts = ", ".join(f"{k}={v}" for k, v in status_counts.items() if v)
    return (f"verdict: {estimates} estimates{first}" + (f" ({counts})" if counts else "")
            + ("" if estimates else ": NO ESTIMATE (exit 3)"))


RATE_MIN, RATE_MAX = 1e-3, 1e6


def _located_bag(path):
    """bags.locate_bag, its error a BadInput (exit 2)."""
    from foa_bringup.bags import BagReadError, locate_bag

    try:
        return locate_bag(path)
    except BagReadError as exc:
        raise BadInput(str(exc)) from None


def cmd_replay(args) -> int:
    import pathlib

    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if args.rate is not None and not (RATE_MIN <= args.rate <= RATE_MAX):
        raise BadInput(f"--rate {args.rate}: must be a number in {RATE_MIN:g}..{RATE_MAX:g}")
    args.bag = str(_located_bag(args.bag))
    if args.rate is not None:
        return _play_at_rate(args)
    parameters, from_bag = _replay_parameters(args)
    remaps = _remap_args(args)
    topics = {parameters.get(name, _estimator_default(name)) for name in (
        "foa_topic", "depth_topic", "gps_fix_topic", "gps_vel_topic", "estimate_topic", "odometry_topic", "path_topic")}
    for item in args.remap or []:
        source = item.partition(":=")[0]
        if source.startswith("/") and source not in topics:
            # (-r FROM:=TO renames the estimator's topic FROM: one it does not have changes nothing)
            print(f"warning: -r {item}: the estimator has no topic {source} (its topics: {', '.join(sorted(topics))}); "
                  "this remap changes nothing", file=sys.stderr)
    kept = {k: v for k, v in from_bag.items() if parameters.get(k) == v}
    if kept:
        print("estimator parameters from the bag's run config: " + " ".join(f"{k}={v}" for k, v in kept.items()))
    overridden = {k: parameters[k] for k in from_bag if k not in kept}
    if overridden:
        print("... overridden by -p / --params-file: " + " ".join(f"{k}={v}" for k, v in overridden.items()))
    if not args.out:
        raise BadInput("--out DIR is required (unless --rate is given)")
    out = pathlib.Path(args.out)
    if (out / "estimates").exists():
        raise BadInput(f"--out {out}: {out / 'estimates'} exists already: choose another folder")
    return _with_view(args, "replay", lambda view: _replay_into(args, out, remaps, parameters, view),
                      datum=parameters.get("datum", _estimator_default("datum")))


def _play_at_rate(args) -> int:
    """foa replay BAG --rate R: the bag's sensor messages to an estimator running elsewhere, on
    the domain it is on (--domain-id, else ROS_DOMAIN_ID); no estimator of its own."""
    from foa_bringup.replay import ReplayError, ReplayInputError, play_at_rate
    from foa_common.isolation import check_domain_id

    ignored = [flag for flag, given in (("--out", args.out), ("-p", args.param), ("--params-file", args.params_file),
                                        ("--foxglove", args.foxglove)) if given]
    if ignored:
        raise BadInput(f"--rate publishes to an estimator running elsewhere: {', '.join(ignored)} would not apply "
                       "(set that estimator's parameters where it runs; lockstep replay: drop --rate)")
    if args.domain_id is not None:
        check_domain_id(args.domain_id)
    if args.rate > 20:
        print(f"note: at {args.rate:g}x the topics are not kept in order with each other (each has its own DDS "
              "queue): an FOA that arrives well before its GPS is rejected (foa_stamp_ahead_of_gps). "
              "foa replay BAG --out DIR (lockstep) is exact at any speed.", file=sys.stderr)
    try:
        played = play_at_rate(args.bag, args.rate, _remap_args(args), domain_id=args.domain_id)
    except ReplayInputError as exc:
        raise BadInput(str(exc)) from None
    except ReplayError as exc:
        print(f"foa replay: {exc}", file=sys.stderr)
        return 1
    print(f"played {played} messages at {args.rate:g}x real time")
    return 0


def _estimator_default(name):
    from foa_estimator.node import PARAMS

    return next(p.default for p in PARAMS if p.name == name)


def _replay_into(args, out, remaps, parameters, view) -> int:
    from foa_bringup.replay import ReplayInputError, ReplayError, ReplayStranger, replay

    created = _make_out(out)
    lease = None
    try:
        lease = domain_lease(args, "replay")
        result = replay(args.bag, out, remaps, progress=not args.no_progress, domain_id=lease.domain_id,
                        parameters=parameters, live=view)
    except (ReplayStranger, ReplayInputError) as exc:
        _remove_created(out, created)
        raise BadInput(str(exc)) from None
    except ReplayError as exc:
        print(f"foa replay: {exc}", file=sys.stderr)
        return 1
    except BaseException:
        _remove_created(out, created)
        raise
    finally:
        if lease is not None:
            lease.release()
    if result.ignored_topics:
        print(f"ignored topics (not estimator inputs): {', '.join(result.ignored_topics)}")
    if result.depth_topic and not result.messages_played.get(result.depth_topic, 0):
        print(f"warning: no depth report on {result.depth_topic} in the bag: the AUV's depth came from the FOAs "
              "alone, weakly (errors of tens of metres in z); remap with -r if they are there under another name",
              file=sys.stderr)
    if result.read_error:
        print(f"warning: {result.read_error}; replayed what could be read", file=sys.stderr)
    rtf = result.sim_time / result.wall_time if result.wall_time > 0 else float("inf")
    print(f"replayed {result.steps} steps ({sum(result.messages_played.values())} messages, "
          f"{result.sim_time:.1f} s of bag time) in {result.wall_time:.2f} s: {rtf:.0f}x real time")
    print(f"{result.estimates} estimates -> {out}/estimates (MCAP) and {out}/estimates.csv")
    rejected = {k: v for k, v in result.counters.items() if v and k not in ("initialised",)}
    if rejected:
        print("estimator counters: " + ", ".join(f"{k}={v}" for k, v in sorted(rejected.items())))
    print(_verdict(result.estimates, result.first_estimate_time, result.status_counts))
    if not result.estimates:
        why = _no_estimate_reason(result.counters, result.messages_played)
        if why:
            print(f"why: {why}")
    return 0 if result.estimates else 3


def _no_estimate_reason(counters: dict, played) -> str:
    """One line on why a replay made no estimate, from the estimator's counters."""
    fixes = sum(v for k, v in played.items() if k.endswith("fix"))
    far = counters.get("gps_fix_far_from_datum", 0)
    if far and far >= 0.9 * max(fixes, 1):
        return (f"{far} of {fixes} GPS fixes are farther from the datum than max_datum_distance: "
                "set -p estimator.datum=[LAT,LON,ALT] near where the bag was recorded")
    gps = {k: v for k, v in counters.items() if k.startswith("gps_") and v}
    foa = {k: v for k, v in counters.items() if k.startswith("foa_") and v}
    top = sorted({**gps, **foa}.items(), key=lambda kv: -kv[1])[:3]
    if top:
        return "most rejected inputs: " + ", ".join(f"{k}={v}" for k, v in top)
    if counters.get("init_deferred") or counters.get("init_unobservable"):
        return "the FOA windows never fixed the AUV state (the USV must manoeuvre: a straight track is unobservable)"
    return ""


def _run_config(args):
    from foa_bringup import runconfig

    cfg = runconfig.load(args.config)
    overrides = list(args.set or [])
    for key in ("case", "mode", "seed", "duration"):
        value = getattr(args, key, None)
        if value is not None:
            overrides.append(f"run.{key}={value}")
    if getattr(args, "steps", None) is not None and getattr(args, "duration", None) is not None:
        raise BadInput(f"--steps {args.steps} and --duration {args.duration:g}: give one of them")
    if getattr(args, "steps", None) is not None:
        if args.steps < 1:
            raise BadInput(f"--steps {args.steps}: must be >= 1")
        step_period = runconfig.apply_overrides(cfg, overrides)["run"]["step_period"]
        overrides.append(f"run.duration={args.steps * step_period}")
    return runconfig.apply_overrides(cfg, overrides)


def cmd_run(args) -> int:
    import datetime
    import pathlib

    from foa_bringup import runconfig

    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if args.chunk_size < 1024:
        raise BadInput(f"--chunk-size {args.chunk_size}: must be >= 1024 bytes")
    cfg = _run_config(args)
    duration, period = cfg["run"]["duration"], cfg["run"]["step_period"]
    steps = runconfig.steps(cfg)
    if abs(steps * period - duration) > 1e-9 * max(1.0, duration):
        # The lockstep moves in whole steps of T0: say so rather than run a different length.
        print(f"foa run: duration {duration:g} s is not a whole number of {period:g}-s steps: running "
              f"{steps} steps, {steps * period:g} s", file=sys.stderr)
    out = pathlib.Path(args.out or pathlib.Path("runs") / (
        f"{cfg['run']['case']}_{cfg['run']['mode']}_seed{cfg['run']['seed']}_"
        f"{datetime.datetime.now().strftime('%Y%m%d-%H%M%S')}"))
    if (out / "bag").exists():
        raise BadInput(f"--out {out}: {out / 'bag'} exists already: choose another folder")
    node_params = runconfig.node_parameters(cfg)
    topics = datum = None
    if args.foxglove:
        from foa_bringup.live_view import run_topics

        topics = run_topics(node_params)
        datum = node_params["estimator"].get("datum", _estimator_default("datum"))
    return _with_view(args, "run", lambda view: _run_into(args, cfg, out, view), topics=topics, datum=datum)


def _run_into(args, cfg, out, view) -> int:
    from foa_bringup.graph import RunError, StrangerError
    from foa_bringup.runner import execute, summary_table

    created = _make_out(out)
    lease = None
    try:
        lease = domain_lease(args, "run")
        summary = execute(cfg, out, processes=args.processes, progress=not args.no_progress,
                          figures=not args.no_figures, chunk_size=args.chunk_size, domain_id=lease.domain_id,
                          live=view)
    except StrangerError as exc:
        if not exc.started:
            _remove_created(out, created)
        raise BadInput(str(exc)) from None
    except RunError as exc:
        print(f"foa run: {exc}", file=sys.stderr)
        return 1
    except BaseException:
        # A recorded bag is kept whatever failed after it began (a Ctrl-C or an error while the
        # metrics and figures are made); only a folder with nothing recorded goes.
        if not (pathlib.Path(out) / "bag").exists():
            _remove_created(out, created)
        else:
            print(f"foa run: stopped after recording; the bag is in {out}/bag", file=sys.stderr)
        raise
    finally:
        if lease is not None:
            lease.release()
    print(f"run folder: {summary.out_dir}")
    print(summary_table(summary, cfg))
    print(_verdict(summary.estimates, summary.first_estimate_time, summary.status_counts))
    if summary.lost:
        print(f"foa run: messages lost in recording: {summary.lost}", file=sys.stderr)
        return 1
    if summary.interrupted:
        return 130
    return 0 if summary.estimates else 3


def cmd_info(args) -> int:
    """Like `ros2 bag info`: files, storage, duration, messages per topic and type, and the run
    config and seed a `foa run` bag carries; a damaged bag is read by a scan and says so."""
    import pathlib

    from foa_bringup.bags import BagReadError, NotMcapError, bag_custom_data, read_messages

    path = _located_bag(args.bag)
    counts, types, first, last, damage = {}, {}, None, None, ""
    try:
        for msg in read_messages(path):
            counts[msg.topic] = counts.get(msg.topic, 0) + 1
            types[msg.topic] = msg.msgtype
            first = msg.log_time_ns if first is None else min(first, msg.log_time_ns)
            last = msg.log_time_ns if last is None else max(last, msg.log_time_ns)
    except NotMcapError as exc:
        raise BadInput(str(exc)) from None
    except BagReadError as exc:
        if not counts:
            raise BadInput(str(exc)) from None
        damage = str(exc)
    files = sorted(path.glob("*.mcap")) + sorted(path.glob("*.db3")) if path.is_dir() else [path]
    size = sum(f.stat().st_size for f in files)
    duration = (last - first) * 1e-9 if counts else 0.0
    print(f"Files:             {', '.join(f.name for f in files)}")
    print(f"Bag size:          {size / 1024:.1f} KiB")
    print(f"Storage id:        {'sqlite3' if any(f.suffix == '.db3' for f in files) else 'mcap'}")
    print(f"Duration:          {duration:.3f} s")
    if counts:
        print(f"Start:             {first * 1e-9:.9f} s")
        print(f"End:               {last * 1e-9:.9f} s")
    print(f"Messages:          {sum(counts.values())}")
    width = max((len(t) for t in counts), default=0)
    for i, topic in enumerate(sorted(counts)):
        label = "Topic information: " if i == 0 else " " * 19
        print(f"{label}Topic: {topic.ljust(width)} | Type: {types[topic]} | Count: {counts[topic]}")
    if damage:
        print(f"Damaged:           {damage}")
    custom = bag_custom_data(path)
    if custom.get("replayed_bag"):
        seed = f" (seed {custom['replayed_seed']})" if custom.get("replayed_seed") else ""
        print(f"Replay of:         {custom['replayed_bag']}{seed}")
    else:
        print(f"Seed:              {custom.get('seed', '(none: not a foa run bag)')}")
    if custom.get("foa_run_config"):
        print("Run config:")
        for line in str(custom["foa_run_config"]).rstrip().splitlines():
            print(f"  {line}")
    return 0


def cmd_repair(args) -> int:
    import pathlib

    from foa_bringup.bags import BagReadError, NotMcapError, repair_bag

    source, out = _located_bag(args.bag), pathlib.Path(args.out)
    if out.exists():
        raise BadInput(f"--out {out}: exists already: choose a new folder")
    parent_created = _make_out(out.parent)
    try:
        result = repair_bag(source, out)
    except (NotMcapError, BagReadError) as exc:
        _remove_created(out.parent, parent_created)
        raise BadInput(str(exc)) from None
    except OSError as exc:
        _remove_created(out.parent, parent_created)
        raise BadInput(f"--out {out}: cannot write there ({exc.strerror or exc})") from None
    print(f"wrote {out}: {result.messages} messages on {len(result.topics)} topics "
          f"from {result.chunks_kept} intact chunks; {len(result.damaged)} damaged chunks or regions skipped")
    for line in result.error.split("; ") if result.error else []:
        print(f"  lost: {line}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="foa", description="FOA-based AUV tracking from a USV: closed-loop runs, bag replay, metrics, "
                                "figures and the paper's study.")
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="one closed-loop run, recorded, with metrics and figures",
                         description="Run both simulators, the estimator, the planner, the lockstep clock and the "
                                     "recorder in sim time (one process by default) and write a run folder: the "
                                     "MCAP bag, config.yaml, metrics.yaml and (with foa_analysis) figures/.")
    run.add_argument("--case", help="AUV case (case1..case5; default from the config: case1)")
    run.add_argument("--mode", help="USV trajectory: optimized, straight, linear_follow, sin_follow_1..3")
    run.add_argument("--seed", type=int, help="seed (default 0)")
    run.add_argument("--steps", type=int, help="number of steps after tick 0 (sets the duration)")
    run.add_argument("--duration", type=float, help="sim time [s]")
    run.add_argument("-p", "--set", action="append", metavar="SECTION.NAME=VALUE",
                     help="override: run.KEY=VALUE or NODE.PARAM=VALUE (auv_sim, usv_sim, estimator, planner)")
    run.add_argument("--config", help="run config YAML laid over foa_bringup/config/run.yaml: the settings and "
                                      "parameters it gives replace run.yaml's, the rest keep run.yaml's")
    run.add_argument("--out", help="run folder (default runs/CASE_MODE_seedS_TIME)")
    run.add_argument("--processes", action="store_true",
                     help="every node its own OS process (as ros2 run starts them) over DDS on loopback")
    run.add_argument("--chunk-size", type=int, default=256 * 1024, metavar="BYTES",
                     help="MCAP chunk size: what a killed recorder can lose at most (default 256 KiB)")
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    run.add_argument("--no-figures", action="store_true", help="skip the figures")
    add_domain_option(run)
    _add_live_options(run)
    run.set_defaults(func=cmd_run)

    rep = sub.add_parser(
        "replay", help="replay a rosbag2 bag (MCAP or sqlite3) into estimator_node",
        description="Feed a bag's sensor topics (FOA, depth, GPS fix and velocity) to estimator_node in "
                    "lockstep, as fast as the estimator allows, and write its estimates to DIR/estimates "
                    "(MCAP rosbag2 bag) and DIR/estimates.csv. With --rate R, play the bag on /clock at R x "
                    "real time instead, for an estimator running in another process.")
    rep.add_argument("bag", help="rosbag2 bag folder (or .mcap / .db3 file, or a foa run folder: its bag/)")
    rep.add_argument("--out", metavar="DIR", help="output folder (created; must not hold estimates/ yet)")
    rep.add_argument("--rate", type=float, metavar="R", help="play at R x real time instead of lockstep")
    rep.add_argument("--no-progress", action="store_true", help="no progress bar")
    rep.add_argument("--no-bag-params", action="store_true",
                     help="ignore the estimator parameters a foa run bag carries (default: use them)")
    _add_ros_options(rep)
    add_domain_option(rep)
    _add_live_options(rep)
    rep.set_defaults(func=cmd_replay)

    info = sub.add_parser("info", help="what a bag holds: topics, types, counts, duration, run config, seed",
                          description="Like `ros2 bag info`, plus the run config and seed of a foa run bag. "
                                      "A damaged bag is read as far as it can be and says so.")
    info.add_argument("bag", help="rosbag2 bag folder (or .mcap / .db3 file, or a foa run folder: its bag/)")
    info.set_defaults(func=cmd_info)

    rpr = sub.add_parser("repair", help="rewrite a bag whose recorder was killed into a complete bag")
    rpr.add_argument("bag", help="the damaged bag folder or .mcap file")
    rpr.add_argument("--out", required=True, help="new bag folder")
    rpr.set_defaults(func=cmd_repair)

    from foa_bringup.plugins import add_commands

    add_commands(sub, builtin=set(sub.choices))

    return parser


def main(argv=None) -> int:
    from foa_bringup.runconfig import ConfigError
    from foa_common.isolation import IsolationError
    from foa_common.params import ParameterError

    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (BadInput, ConfigError, IsolationError, ParameterError) as exc:
        print(f"foa {args.command}: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        # Ctrl-C where a command has no handler of its own (foa run stops cleanly by itself).
        print(f"foa {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # `foa info BAG | head`: the reader left; say nothing more (as a Unix tool does).
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    # Through the module's own name, so that the add-ons' `foa_bringup.cli.BadInput` is the one
    # main() catches (under __main__ it would be a second copy of this module).
    from foa_bringup.cli import main as _main

    sys.exit(_main())

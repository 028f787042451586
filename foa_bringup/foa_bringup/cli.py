"""The `foa` command: the user's entry point to the stack (`ros2 run foa_bringup foa ...`).

Subcommands available now: `replay`. The closed-loop `run`, `sweep` and `plot` arrive with the
closed-loop work and are not offered before they exist.
"""

from __future__ import annotations

import argparse
import os
import sys


def _ros_args(args) -> list:
    out = []
    for f in args.params_file or []:
        out += ["--params-file", f]
    for p in args.param or []:
        out += ["-p", p]
    for r in args.remap or []:
        out += ["-r", r]
    return out


def _add_ros_options(parser):
    parser.add_argument("--params-file", action="append", metavar="FILE",
                        help="estimator parameters file (ROS 2 params YAML); repeatable")
    parser.add_argument("-p", "--param", action="append", metavar="NAME:=VALUE",
                        help="one estimator parameter, as with --ros-args -p; repeatable")
    parser.add_argument("-r", "--remap", action="append", metavar="FROM:=TO",
                        help="topic remapping, as with --ros-args -r; repeatable")


def cmd_replay(args) -> int:
    from foa_bringup.replay import ReplayError, play_at_rate, replay

    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    try:
        if args.rate is not None:
            played = play_at_rate(args.bag, args.rate, _ros_args(args))
            print(f"played {played} messages at {args.rate}x real time")
            return 0
        if not args.out:
            print("foa replay: --out DIR is required (unless --rate is given)", file=sys.stderr)
            return 2
        result = replay(args.bag, args.out, _ros_args(args), progress=not args.no_progress)
    except ReplayError as exc:
        print(f"foa replay: {exc}", file=sys.stderr)
        return 1
    if result.ignored_topics:
        print(f"ignored topics (not estimator inputs): {', '.join(result.ignored_topics)}")
    if result.read_error:
        print(f"warning: {result.read_error}; replayed what could be read", file=sys.stderr)
    rtf = result.sim_time / result.wall_time if result.wall_time > 0 else float("inf")
    print(f"replayed {result.steps} steps ({sum(result.messages_played.values())} messages, "
          f"{result.sim_time:.1f} s of bag time) in {result.wall_time:.2f} s: {rtf:.0f}x real time")
    print(f"{result.estimates} estimates -> {args.out}/estimates (MCAP) and {args.out}/estimates.csv")
    rejected = {k: v for k, v in result.counters.items() if v and k not in ("initialised",)}
    if rejected:
        print("estimator counters: " + ", ".join(f"{k}={v}" for k, v in sorted(rejected.items())))
    return 0 if not result.read_error else 3


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="foa", description="FOA-based AUV tracking from a USV: replay recorded bags into the estimator.")
    sub = parser.add_subparsers(dest="command", required=True)
    rep = sub.add_parser(
        "replay", help="replay a rosbag2 bag (MCAP or sqlite3) into estimator_node",
        description="Feed a bag's sensor topics (FOA, depth, GPS fix and velocity) to estimator_node in "
                    "lockstep, as fast as the estimator allows, and write its estimates to DIR/estimates "
                    "(MCAP rosbag2 bag) and DIR/estimates.csv. With --rate R, play the bag on /clock at R x "
                    "real time instead, for an estimator running in another process.")
    rep.add_argument("bag", help="rosbag2 bag folder (or .mcap / .db3 file)")
    rep.add_argument("--out", metavar="DIR", help="output folder (created; must not hold estimates/ yet)")
    rep.add_argument("--rate", type=float, metavar="R", help="play at R x real time instead of lockstep")
    rep.add_argument("--no-progress", action="store_true", help="no progress bar")
    _add_ros_options(rep)
    rep.set_defaults(func=cmd_replay)
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())

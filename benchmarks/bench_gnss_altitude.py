"""The closed loop with a GNSS whose altitude misses the sea surface (issue 10, real vehicles):
NavSatFix altitude is height above the WGS 84 ellipsoid, off the sea surface by the geoid
undulation (about -33 m off Monterey) and the tide. Played by the estimator's and the
planner's datum altitude OFFSET metres above the simulators'. Per case and `usv_height`
(sea_surface, the default: the USV's hydrophone at z = -hydrophone_depth; gps_altitude: the
fix's altitude as the USV's z, the reading before session 16): runs diverged by model.md's
test and the median position RMSE.

    python benchmarks/bench_gnss_altitude.py [--cases case1,case3] [--seeds 8] [--offset 33]
        [--duration 300]

Each run is the fast path of `foa run` (foa_bringup.graph.run_direct), optimized trajectory,
seeds 0..SEEDS-1. Session 16 (`--seeds 8`): sea_surface 0 of 8 diverged in both cases (median
RMSE 4.96 and 6.02 m), gps_altitude 8 of 8 in both (21.21 and 19.33 m).
"""

from __future__ import annotations

import argparse
import os
import statistics

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

from foa_analysis import metrics, tables  # noqa: E402
from foa_bringup import runconfig  # noqa: E402
from foa_bringup.graph import run_direct  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", default="case1,case3")
    parser.add_argument("--seeds", type=int, default=8, help="seeds 0..SEEDS-1")
    parser.add_argument("--offset", type=float, default=33.0, help="datum altitude above the simulators' [m]")
    parser.add_argument("--duration", type=float, default=300.0)
    args = parser.parse_args()
    base = runconfig.load()
    lat, lon, alt = runconfig.node_parameters(base)["estimator"]["datum"]   # (usv_sim.datum, which it takes)
    datum = f"[{lat},{lon},{alt + args.offset}]"
    print(f"datum altitude {args.offset:g} m above the simulators' ({datum}); {args.seeds} seeds, {args.duration:g} s")
    print(f"{'case':6s} {'usv_height':13s} {'diverged':>9s} {'median RMSE [m]':>16s}")
    for case in args.cases.split(","):
        for height in ("sea_surface", "gps_altitude"):
            diverged, rmse = 0, []
            for seed in range(args.seeds):
                cfg = runconfig.apply_overrides(base, [
                    f"run.case={case}", "run.mode=optimized", f"run.seed={seed}", f"run.duration={args.duration}",
                    f"estimator.datum={datum}", f"planner.datum={datum}",
                    f"estimator.usv_height={height}", f"planner.usv_height={height}"])
                result = metrics.run_metrics(tables.from_messages(run_direct(cfg).messages),
                                             cfg["run"]["divergence_error"])
                diverged += bool(result.diverged)
                rmse.append(result.rmse_position)
            print(f"{case:6s} {height:13s} {diverged:>4d} of {args.seeds:<2d} {statistics.median(rmse):16.2f}",
                  flush=True)


if __name__ == "__main__":
    main()

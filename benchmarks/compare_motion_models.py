"""Motion models side by side on foreign bags (tests/foreign_bags.py, an independent
generator), each bag replayed through estimator_node on a DirectBus with the datum and the
variant's parameters only. One JSON line per bag and variant: wall time, estimates, first
estimate ping, second-half RMSE and RMSE / posterior CRLB (ratio), 3-sigma box coverage
(inside3), per-axis NEES, the mean manoeuvre probability (the last model's) over the second
half.

    python benchmarks/compare_motion_models.py [--geometries circle,weave,weave_ahead]
        [--seeds 0,1,2] [--variants '{"cv": {"motion_model": "cv"}, "imm": {"motion_model": "imm"}}']
"""

import argparse
import json
import pathlib
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tests"))

import foreign_bags as fb  # noqa: E402
import rclpy  # noqa: E402
from rclpy.context import Context  # noqa: E402

from foa_bringup.direct_replay import replay_direct  # noqa: E402
from foa_bringup.replay import write_csv  # noqa: E402
from foa_common.isolation import lease_domain  # noqa: E402

DEFAULT_VARIANTS = '{"cv": {"motion_model": "cv"}, "imm": {"motion_model": "imm"}}'


def compare(geometries, seeds, variants, context):
    for geometry in geometries:
        for seed in seeds:
            scenario = fb.ForeignScenario(geometry=geometry, seed=seed)
            data = fb.generate(scenario)
            folder = pathlib.Path(tempfile.mkdtemp())
            fb.write_bag(folder / "bag", data)
            bound = fb.pcrlb(data)
            for label, params in variants.items():
                started = time.time()
                result = replay_direct(folder / "bag", {"datum": list(scenario.datum), **params}, context=context)
                wall = time.time() - started
                write_csv(folder / f"{label}.csv", result.estimates)
                ev = fb.evaluate(folder / f"{label}.csv", data, estimates_bag=None, bound=bound)
                half = result.estimates[len(result.estimates) // 2:]
                probabilities = [list(m.model_probabilities) for m in half if len(m.model_probabilities) > 1]
                manoeuvre = float(np.mean([p[-1] for p in probabilities])) if probabilities else None
                print(json.dumps(dict(
                    geometry=geometry, seed=seed, variant=label, wall=round(wall, 1), estimates=ev.get("estimates"),
                    first=ev.get("first_estimate_ping"), rmse=ev.get("rmse_3d"), ratio=ev.get("rmse_over_pcrlb"),
                    inside3=ev.get("inside_3sigma_box"), nees_axis=ev.get("nees_per_axis"),
                    window_lost=ev.get("window_lost"), mean_manoeuvre_prob=manoeuvre)), flush=True)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--geometries", default="circle,weave,weave_ahead", help="foreign geometries, comma-separated")
    parser.add_argument("--seeds", default="0,1,2", help="generator seeds, comma-separated")
    parser.add_argument("--variants", default=DEFAULT_VARIANTS,
                        help="JSON: {label: {estimator parameter: value}} (default: %(default)s)")
    args = parser.parse_args()
    variants = json.loads(args.variants)
    with lease_domain() as lease:
        context = Context()
        rclpy.init(context=context, domain_id=lease.domain_id)
        try:
            compare(args.geometries.split(","), [int(s) for s in args.seeds.split(",")], variants, context)
        finally:
            rclpy.try_shutdown(context=context)


if __name__ == "__main__":
    main()

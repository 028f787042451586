"""motion_model cv vs imm on foreign bags (tests/foreign_bags.py), replayed through estimator_node on a DirectBus:
  python benchmarks/compare_motion_models.py circle,weave,weave_ahead 0,1,2 '{"cv": {"motion_model": "cv"}, "imm": {"motion_model": "imm"}}'
One JSON line per bag and variant: second-half rmse / PCRLB (ratio), 3-sigma box coverage (inside3), mean manoeuvre probability."""
import sys, time, tempfile, pathlib, json
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tests"))
import numpy as np
import rclpy
from rclpy.context import Context
import foreign_bags as fb
from foa_bringup.direct_replay import replay_direct
from foa_bringup.replay import write_csv
ctx = Context(); rclpy.init(context=ctx, domain_id=78)
geoms = sys.argv[1].split(",")
seeds = [int(s) for s in sys.argv[2].split(",")]
variants = json.loads(sys.argv[3])
for g in geoms:
    for seed in seeds:
        sc = fb.ForeignScenario(geometry=g, seed=seed)
        data = fb.generate(sc)
        d = pathlib.Path(tempfile.mkdtemp())
        fb.write_bag(d / "bag", data)
        bound = fb.pcrlb(data)
        for label, params in variants.items():
            t = time.time()
            r = replay_direct(d / "bag", {"datum": list(sc.datum), **params}, context=ctx)
            el = time.time() - t
            write_csv(d / f"{label}.csv", r.estimates)
            ev = fb.evaluate(d / f"{label}.csv", data, estimates_bag=None, bound=bound)
            mp = [list(m.model_probabilities) for m in r.estimates[len(r.estimates)//2:]] if r.estimates and hasattr(r.estimates[0], "model_probabilities") else []
            man = float(np.mean([p[-1] for p in mp if len(p) > 1])) if any(len(p) > 1 for p in mp) else None
            out = dict(geometry=g, seed=seed, variant=label, wall=round(el, 1), estimates=ev.get("estimates"),
                       first=ev.get("first_estimate_ping"), rmse=ev.get("rmse_3d"), ratio=ev.get("rmse_over_pcrlb"),
                       inside3=ev.get("inside_3sigma_box"), nees_axis=ev.get("nees_per_axis"), window_lost=ev.get("window_lost"),
                       mean_manoeuvre_prob=man)
            print(json.dumps(out), flush=True)
rclpy.try_shutdown(context=ctx)

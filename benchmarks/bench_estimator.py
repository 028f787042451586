"""Estimator benchmark: accuracy on foreign bags, per-FOA cost against FilterPy, consistency.

Prints, in one run:
1. per foreign geometry (tests/foreign_bags.py, an independent generator; replayed with the
   defaults and the datum only, through estimator_node on a DirectBus): the ping of the first
   estimate, the first ping whose window of N FOAs is observable at the truth (window Fisher
   information full rank), their difference (target <= 20 pings), the second-half position
   RMSE over the posterior CRLB (target <= 1.5), the fraction of second-half estimates whose
   covariance covers the truth (3-dof, 99.7 %), the mean NIS of the second half's FOAs (1 dof:
   about 1 when the filter's innovation variance S is right; below 1 where S is conservative:
   the GPS associator takes the larger of the two samples' covariances, twice the interpolated
   one for white GPS noise halfway between samples); then, after each fault (late start, clock
   jump -100 s, one-hour gap, 3000-FOA burst, a stamp in 2038, stamps swapped in pairs), the
   pings to an estimate that covers the truth again and to TRACKING (target: within 30 pings);
2. the median time of `FoaTracker.add_foa` in steady state per method, and of FilterPy's
   `ExtendedKalmanFilter.update` on the same 6-state FOA problem (same measurement function
   and Jacobian, compiled; FilterPy is a benchmark-only dependency, pinned), with the ratio
   (target: the iterated EKF <= 0.15 ms);
3. the average NEES of each method over --runs seeds of the simulator-core scenario (6-dof,
   with the 95 % chi-square interval).
Run with the workspace sourced: `python benchmarks/bench_estimator.py [--runs 50] [--seeds 3]`;
`--geometries survey,weave --first-seed 300 --seeds 21` scores only those geometries, on seeds
300-320.
"""

import argparse
import math
import pathlib
import statistics
import sys
import tempfile
import time

import numpy as np
from scipy.stats import chi2

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tests"))
import foreign_bags as fb  # noqa: E402
from scenario import Scenario, feed  # noqa: E402

from foa_estimator import METHODS, EstimatorConfig, FoaTracker  # noqa: E402
from foa_model import compiled  # noqa: E402
from foa_model import measurement_model as model  # noqa: E402

NOISE = dict(foa_noise=True, sound_speed_std=1.0, gps_position_std=0.5, gps_velocity_std=0.02,
             auv_accel_variance=1e-6, depth_std=0.1, depth_loss=0.2)
FOREIGN = {
    "circle": ("circle", {}),
    "weave": ("weave", {}),
    "weave_ahead": ("weave_ahead", {}),
    "T0_1s": ("weave", {"ping_period": 1.0, "n_pings": 600}),
    "T0_3s": ("circle", {"ping_period": 3.0, "n_pings": 300}),
    "f0_9kHz": ("weave_ahead", {"carrier_frequency": 9000.0}),
    "northern_datum_15kHz": ("circle", {"carrier_frequency": 15000.0, "datum": (64.1, -21.9, 30.0)}),
    "diving": ("weave", {"dive_rate": 0.2, "start_depth": 40.0}),
    # the generator's survey AUV (1.5 m/s, legs joined by 90 deg turns at 0.02 rad/s: issue 13)
    "survey": ("survey", {}),
    # faster AUVs than the generator's 1.5 m/s (the survey's legs are joined by turns: issue 13)
    "weave_3.5mps": ("weave", {"auv_speed": 3.5}),
    "survey_3mps": ("survey", {"auv_speed": 3.0}),
    "survey_3.6mps": ("survey", {"auv_speed": 3.6}),
    "weave_ahead_2.5mps": ("weave_ahead", {"auv_speed": 2.5}),
    "circle_3mps": ("circle", {"auv_speed": 3.0}),
}


def first_observable_ping(data, window):
    """First ping whose last `window` FOAs give a full-rank, well-conditioned window FIM at
    the truth (the estimator's own model, the truth's effective variances)."""
    t = data.truth
    bound = fb.pcrlb(data)
    f0 = data.scenario.carrier_frequency
    for k in range(window - 1, len(t.t_recv)):
        idx = np.arange(k - window + 1, k + 1)
        x_now = np.concatenate([t.auv_pos_recv[k], t.auv_vel_recv[k]])
        dt = t.t_recv[idx] - t.t_recv[k]
        try:
            info = model.fisher_information(x_now, dt, t.usv_pos_recv[idx], t.usv_vel_recv[idx], f0,
                                            data.scenario.sound_speed, bound.foa_variance[idx])
        except model.MeasurementModelError:
            continue
        info[2, 2] += 1.0 / data.scenario.depth_std ** 2
        if model.crlb(info).observable:
            return k
    return None


def foreign_accuracy(seeds, context, names=None):
    from foa_bringup.direct_replay import replay_direct
    from test_estimator_foreign import COVER_3DOF, _nees, _scored

    print("foreign bags (defaults + datum), seeds", list(seeds))
    print(f"{'geometry':22s} {'first est':>9s} {'observable':>10s} {'delay':>6s} {'RMSE/PCRLB':>10s} {'covered':>8s} "
          f"{'mean NIS':>8s}")
    ratios = []
    for name, (geometry, extra) in FOREIGN.items():
        if names and name not in names:
            continue
        for seed in seeds:
            data = fb.generate(fb.ForeignScenario(geometry=geometry, seed=seed, **extra))
            with tempfile.TemporaryDirectory() as tmp:
                bag = pathlib.Path(tmp) / "bag"
                fb.write_bag(bag, data)
                result = replay_direct(bag, {"datum": list(data.scenario.datum)}, context=context)
            rows = _scored(result.estimates, data)
            n = data.scenario.n_pings
            second = [r for r in rows if r[0] >= n // 2 and r[1] != 3]
            bound = fb.pcrlb(data)
            rmse = math.sqrt(np.mean([r[2] @ r[2] for r in second]))
            pcrlb = math.sqrt(np.mean([bound.position_std[r[0]] ** 2 for r in second]))
            covered = np.mean([_nees(r) <= COVER_3DOF for r in second])
            # The innovations' consistency over the second half (1 dof: mean 1): what the filter's
            # S says of the FOAs it took, independent of the truth.
            nis = [e.normalized_innovation_squared for e in result.estimates[len(result.estimates) // 2:]
                   if math.isfinite(e.normalized_innovation_squared)]
            first = rows[0][0] if rows else None
            obs = first_observable_ping(data, 8)
            delay = None if first is None or obs is None else first - obs
            ratios.append(rmse / pcrlb)
            print(f"{name + ' #' + str(seed):22s} {first!s:>9s} {obs!s:>10s} {delay!s:>6s} {rmse / pcrlb:10.2f} "
                  f"{covered:8.2f} {statistics.fmean(nis) if nis else math.nan:8.2f}")
    print(f"RMSE/PCRLB over all: median {statistics.median(ratios):.2f}, max {max(ratios):.2f} (target <= 1.5)")


def fault_recovery(context, cases=(("circle", 41), ("weave", 42))):
    """Pings from the end of each fault to the first estimate whose covariance covers the
    truth (3-dof, 99.7 %), and to the first TRACKING one that does."""
    from foa_bringup.direct_replay import replay_direct
    from test_estimator_foreign import COVER_3DOF, FAULTS, _nees, _scored

    print("faults (defaults + datum): pings from the fault's end to a covering estimate / to TRACKING and covering")
    for geometry, seed in cases:
        base = fb.generate(fb.ForeignScenario(geometry=geometry, seed=seed, n_pings=400))
        for name, fault in FAULTS.items():
            data = fault(base)
            end = data.faults[-1].ping + (40 if name == "swap_pairs" else 0)
            with tempfile.TemporaryDirectory() as tmp:
                bag = pathlib.Path(tmp) / "bag"
                fb.write_bag(bag, data)
                result = replay_direct(bag, {"datum": list(data.scenario.datum)}, context=context)
            after = [r for r in _scored(result.estimates, data) if r[0] >= end]
            covering = [r for r in after if r[1] != 3 and _nees(r) <= COVER_3DOF]
            tracking = [r for r in covering if r[1] == 1]
            print(f"  {geometry} #{seed} {name:12s} covering +{covering[0][0] - end if covering else None}, "
                  f"tracking +{tracking[0][0] - end if tracking else None}")


def update_times(method, steps=200, motion_model="cv", repeats=3):
    """add_foa wall times in steady state (after the batch phase), `repeats` fresh trackers."""
    foas, depths, _ = Scenario(steps=steps, seed=1, usv_pattern="orbit", **NOISE).run()
    times = []
    for _ in range(repeats):
        times += _update_times_once(method, motion_model, foas, depths)
    return times, foas, None


def _update_times_once(method, motion_model, foas, depths):
    tracker = FoaTracker(EstimatorConfig(motion_model=motion_model, method=method, accel_noise_variance=1e-6))
    times = []
    for foa in foas:
        for d in depths:
            if d.sequence == foa.sequence:
                tracker.add_depth(d)
        steady = tracker.state.initialised and not tracker.state.batch
        start = time.perf_counter()
        tracker.add_foa(foa)
        if steady:
            times.append(time.perf_counter() - start)
    return times


def filterpy_times(foas):
    """FilterPy's ExtendedKalmanFilter predict-free update on the same FOA problem: the same
    compiled measurement function and Jacobian, the same variance."""
    from filterpy.kalman import ExtendedKalmanFilter

    ekf = ExtendedKalmanFilter(dim_x=6, dim_z=1)
    first = foas[0]
    ekf.x = np.array([40.0, 80.0, -100.0, 1.6, 1.2, 0.0]) + 1.0
    ekf.P = np.eye(6) * 4.0
    h = np.empty(6)
    times = []
    for o in foas[1:]:
        def hx(x, o=o):
            status, g, _ = compiled.foa_measurement(x, 0.0, o.usv_position, o.usv_velocity, o.carrier_frequency,
                                                    1500.0, True, o.variance, o.usv_velocity_cov,
                                                    o.usv_position_cov, 1.0, -100.0, 2.0, 1.0, 1e-12, h)
            return np.array([g])

        def jac(x, o=o):
            compiled.foa_measurement(x, 0.0, o.usv_position, o.usv_velocity, o.carrier_frequency, 1500.0, True,
                                     o.variance, o.usv_velocity_cov, o.usv_position_cov, 1.0, -100.0, 2.0, 1.0,
                                     1e-12, h)
            return h.reshape(1, 6).copy()

        _, _, R = compiled.foa_measurement(ekf.x, 0.0, o.usv_position, o.usv_velocity, o.carrier_frequency, 1500.0,
                                           True, o.variance, o.usv_velocity_cov, o.usv_position_cov, 1.0, -100.0,
                                           2.0, 1.0, 1e-12, h)
        ekf.x[:3] += ekf.x[3:] * (o.time - first.time)   # keep the state near the geometry
        first = o
        start = time.perf_counter()
        ekf.update(np.array([o.frequency]), jac, hx, R=np.array([[R]]))
        times.append(time.perf_counter() - start)
    return times


def nees(method, runs):
    per_run, first = [], []
    for seed in range(runs):
        foas, depths, truth = Scenario(steps=50, seed=seed, usv_pattern="zigzag", **NOISE).run()
        tracker = FoaTracker(EstimatorConfig(motion_model="cv", method=method, accel_noise_variance=1e-6))
        estimates = feed(tracker, foas, depths)
        ks = [k for k, e in enumerate(estimates) if e is not None and e.x is not None]
        if not ks:
            continue
        first.append(ks[0])
        per_run.append(np.mean([(estimates[k].x - truth[k]) @ np.linalg.solve(estimates[k].P, estimates[k].x - truth[k])
                                for k in ks[3:]]))
    return float(np.mean(per_run)), len(per_run), first


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=50, help="seeds for the NEES")
    parser.add_argument("--seeds", type=int, default=2, help="seeds per foreign geometry")
    parser.add_argument("--first-seed", type=int, default=100, help="first seed of each foreign geometry")
    parser.add_argument("--geometries", default="", metavar="NAME,...",
                        help=f"only these foreign geometries (of {', '.join(FOREIGN)}), and no fault or timing part")
    parser.add_argument("--skip-foreign", action="store_true")
    args = parser.parse_args()
    names = [n for n in args.geometries.split(",") if n]
    unknown = sorted(set(names) - set(FOREIGN))
    if unknown:
        parser.error(f"unknown --geometries {unknown}; known: {', '.join(FOREIGN)}")
    if not args.skip_foreign:
        import rclpy
        from rclpy.context import Context

        from foa_common.isolation import lease_domain

        # (a domain of its own, leased as foa run leases one: another graph on this machine
        # neither sees nor disturbs it)
        with lease_domain() as lease:
            context = Context()
            rclpy.init(context=context, domain_id=lease.domain_id)
            try:
                foreign_accuracy(range(args.first_seed, args.first_seed + args.seeds), context, names)
                if not names:
                    fault_recovery(context)
            finally:
                rclpy.try_shutdown(context=context)
        if names:
            return
    baseline = None
    for method in METHODS:
        t, foas, _ = update_times(method)
        if baseline is None:
            baseline = statistics.median(filterpy_times(foas))
            print(f"FilterPy ExtendedKalmanFilter.update (same problem): median {baseline * 1e3:.3f} ms")
        med = statistics.median(t)
        print(f"{method} (cv): add_foa median {med * 1e3:.3f} ms over {len(t)} FOAs, {med / baseline:.1f} x FilterPy's "
              f"update" + (f" (target <= 0.15 ms: ratio {med / 0.15e-3:.2f})" if method == "iterated_ekf" else ""))
    imm_t, cv_t = [], []
    for _ in range(5):      # alternating rounds: a change in the machine's load hits both alike
        imm_t += update_times("iterated_ekf", motion_model="imm", repeats=1)[0]
        cv_t += update_times("iterated_ekf", repeats=1)[0]
    med_imm, med_cv = statistics.median(imm_t), statistics.median(cv_t)
    models = len(EstimatorConfig().imm_model_names)
    print(f"iterated_ekf + imm (the node's default, {models} models): add_foa median {med_imm * 1e3:.3f} ms "
          f"(ratio to the 0.15 ms target {med_imm / 0.15e-3:.2f}), {med_imm / baseline:.1f} x FilterPy's update, "
          f"{med_imm / med_cv:.2f} x the single CV model (target <= 2)")
    low, high = chi2.ppf([0.025, 0.975], 6 * args.runs) / args.runs
    for method in METHODS:
        mean, initialised, first = nees(method, args.runs)
        print(f"{method}: average NEES {mean:.2f} over {initialised} runs (95% interval [{low:.2f}, {high:.2f}]); "
              f"first estimate at ping {np.median(first):.0f} (median, max {max(first)})")


if __name__ == "__main__":
    main()

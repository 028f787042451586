"""Fast tests of the independent foreign-bag generator itself (tests/foreign_bags.py): its
physics against equations written out here, its PCRLB, its fault transforms, its bags."""

import math
from dataclasses import replace

import numpy as np
import pymap3d
import pytest

import foreign_bags as fb

CSV_COLUMNS = ["stamp", "status", "x", "y", "z", "vx", "vy", "vz", "std_x", "std_y", "std_z",
               "std_vx", "std_vy", "std_vz", "crlb_x", "crlb_y", "crlb_z", "num_foa_used",
               "num_depth_used", "nis"]


@pytest.fixture(scope="module")
def weave():
    return fb.generate(fb.ForeignScenario(geometry="weave", n_pings=300, seed=4))


def test_zero_noise_zero_delay_foa_is_eq9():
    s = fb.ForeignScenario(geometry="circle", n_pings=60, acoustic_noise=False, sound_speed_std=0.0,
                           propagation_delay=False, carrier_frequency=14e3)
    d = fb.generate(s)
    t = d.truth.t_emit
    assert np.array_equal(d.truth.t_recv, t)
    pu, vu = d.auv_state(t)
    ps, vs = d.usv_state(t)
    got = np.array([r.frequency for r in d.foa])
    for k in range(len(t)):
        e = (ps[k] - pu[k]) / math.sqrt(sum((ps[k] - pu[k]) ** 2))
        vs_perp = sum(vs[k] * e)
        vu_perp = sum(vu[k] * e)
        want = 14e3 * (1500.0 - vs_perp) / (1500.0 - vu_perp)
        assert abs(got[k] - want) < 1e-9
    # sanity of sign: an approaching AUV (v_u.e > 0) raises the frequency, all else equal
    assert fb.foa_equation(1e4, 1500.0, np.zeros(3), np.array([1.0, 0, 0]), np.array([1.0, 0, 0])) > 1e4


def test_delay_is_the_travel_time_and_geometry_is_close_range():
    for g in fb.GEOMETRIES:
        d = fb.generate(fb.ForeignScenario(geometry=g, n_pings=200, seed=1))
        tr = d.truth
        ps, _ = d.usv_state(tr.t_recv)
        l = np.linalg.norm(ps - tr.auv_pos_emit, axis=1)
        np.testing.assert_allclose(tr.t_recv - tr.t_emit, l / tr.sound_speed, rtol=0, atol=1e-12)
        horiz = np.linalg.norm(tr.usv_pos_recv[:, :2] - tr.auv_pos_recv[:, :2], axis=1)
        assert horiz.max() <= 100.0, g
        assert np.all(tr.sound_speed != 1500.0)             # per-ping jitter
        np.testing.assert_allclose(np.diff(tr.t_emit), d.scenario.ping_period)


def test_velocities_are_derivatives_of_positions():
    for g in fb.GEOMETRIES:
        d = fb.generate(fb.ForeignScenario(geometry=g, n_pings=200, dive_rate=0.1, seed=2))
        t = np.linspace(11.03, 390.0, 77)
        h = 1e-4
        for state in (d.auv_state, d.usv_state):
            p1, _ = state(t + h)
            p0, _ = state(t - h)
            _, v = state(t)
            np.testing.assert_allclose((p1 - p0) / (2 * h), v, atol=2e-4)
        _, v = d.auv_state(t)
        np.testing.assert_allclose(d.auv.nominal(t)[1][:, 2], -0.1)      # diving: depth grows at dive_rate
        assert np.all(np.abs(v[:, 2] + 0.1) < 5 * np.sqrt(d.scenario.auv_accel_noise_variance * t))


def test_survey_turns_are_90_degrees_at_the_turn_rate():
    d = fb.generate(fb.ForeignScenario(geometry="survey", n_pings=400))
    t = np.arange(0, 800, 0.5)
    _, _, psi, om = d.auv.nominal(t)
    assert set(np.round(np.unique(om), 6)) <= {0.0, 0.02, -0.02}
    turns = d.auv.segs[d.auv.segs[:, 4] != 0]
    np.testing.assert_allclose(np.diff(d.auv.segs[:, 3])[np.nonzero(d.auv.segs[:-1, 4])[0]],
                               np.sign(turns[:-1, 4]) * math.pi / 2 if len(turns) > 1 else [], atol=1e-9)


def test_noise_acoustic_model_and_reported_variance(weave):
    # model.md's check of eqs. 11-12: 70 m, 5 kHz -> -63.07 dB(Hz^2)
    assert abs(10 * math.log10(fb.acoustic_variance(70.0, 5e3)) + 63.07) < 0.05
    tr = weave.truth
    got = np.array([r.frequency for r in weave.foa])
    z = (got - tr.foa_clean) / np.sqrt(tr.acoustic_variance)
    assert 0.8 < z.std() < 1.2 and abs(z.mean()) < 0.3
    np.testing.assert_allclose([r.frequency_variance for r in weave.foa], tr.acoustic_variance)
    unknown = fb.generate(replace(weave.scenario, report_frequency_variance=False))
    assert all(r.frequency_variance == 0.0 for r in unknown.foa)
    lost = 1 - len(weave.depth) / len(weave.foa)
    assert 0.1 < lost < 0.3
    np.testing.assert_allclose([r.depth for r in weave.depth],
                               [-tr.auv_pos_emit[r.ping, 2] for r in weave.depth], atol=0.5)
    assert all(r.stamp_ns == weave.stamp_ns(tr.t_emit[r.ping]) for r in weave.depth)


def test_gps_stream(weave):
    s, tr = weave.scenario, weave.truth
    stamps = np.array([r.stamp_ns for r in weave.gps])
    assert np.all(np.diff(stamps) == 500_000_000)                       # 2 Hz
    assert stamps[0] > 1.75e18                                          # wall-clock epoch
    phase = ((tr.t_recv - tr.gps_t[0]) / 0.5) % 1.0
    assert np.all((phase > 1e-3) & (phase < 1 - 1e-3))                  # not aligned with pings
    enu = np.array([pymap3d.geodetic2enu(r.lat, r.lon, r.alt, *s.datum) for r in weave.gps])
    t = tr.gps_t
    err = np.array([np.interp(tr.t_recv, t, enu[:, i]) for i in range(3)]).T - tr.usv_pos_recv
    assert np.sqrt(np.mean(err ** 2)) < 2.0 and np.sqrt(np.mean(err ** 2)) > 0.5
    vel = np.array([r.velocity for r in weave.gps])
    assert 0.03 < np.std(vel - tr.gps_vel) < 0.07
    assert weave.gps[0].position_variance == (1.5 ** 2,) * 3


def test_pcrlb_decreases_and_settles():
    for g in ("circle", "weave"):
        d = fb.generate(fb.ForeignScenario(geometry=g, n_pings=300, seed=5))
        b = d.pcrlb()
        s = b.position_std
        assert s[0] > 500 and s[20] < s[0] / 10 and s[-100:].mean() < s[20:50].mean()
        last = s[-100:]                      # settled: bounded, varying with the periodic geometry only
        assert last.max() / last.min() < 4 and last.max() < 10, g
        assert np.all(np.linalg.eigvalsh(b.cov[-1]) > 0)
        # effective variance dominated by the GPS velocity term, ~(f0/c * 0.05)^2
        assert np.median(np.sqrt(b.foa_variance)) == pytest.approx(12e3 / 1500 * 0.05, rel=0.5)


def test_pcrlb_model_matches_generator_and_jacobian():
    s = fb.ForeignScenario(geometry="weave", n_pings=40, acoustic_noise=False, sound_speed_std=0.0,
                           auv_accel_noise_variance=0.0)
    d = fb.generate(s)
    tr = d.truth
    g, e, tau = fb._nominal_foa(s.carrier_frequency, s.sound_speed, tr.usv_pos_recv, tr.usv_vel_recv,
                                tr.auv_pos_recv, tr.auv_vel_recv)
    np.testing.assert_allclose(g, tr.foa_clean, atol=1e-8)
    np.testing.assert_allclose(tau, tr.t_recv - tr.t_emit, atol=1e-12)
    # model.md's dg/dv_u and dg/dp_u at the emission point; with the state at reception the
    # emission point is p - tau v, so dg/dv = dg/dv_u - tau dg/dp_u (dtau/dx neglected)
    f0, c0 = s.carrier_frequency, s.sound_speed
    vs, vu = tr.usv_vel_recv, tr.auv_vel_recv
    a = c0 - np.sum(vs * e, axis=1)
    b = c0 - np.sum(vu * e, axis=1)
    l = tr.range
    dgdv = (f0 * a / b ** 2)[:, None] * e
    proj = np.eye(3)[None] - e[:, :, None] * e[:, None, :]
    dgdp = f0 * np.einsum("nij,nj->ni", proj, b[:, None] * vs - a[:, None] * vu) / (l * b * b)[:, None]
    want = dgdv - tau[:, None] * dgdp
    h = 1e-3
    for j in range(3):
        dv = np.zeros(3)
        dv[j] = h
        gp = fb._nominal_foa(s.carrier_frequency, s.sound_speed, tr.usv_pos_recv, tr.usv_vel_recv,
                             tr.auv_pos_recv, tr.auv_vel_recv + dv)[0]
        gm = fb._nominal_foa(s.carrier_frequency, s.sound_speed, tr.usv_pos_recv, tr.usv_vel_recv,
                             tr.auv_pos_recv, tr.auv_vel_recv - dv)[0]
        np.testing.assert_allclose((gp - gm) / (2 * h), want[:, j], rtol=1e-3, atol=1e-5)


def test_faults(weave):
    d = weave
    n = len(d.foa)
    late = fb.late_start(d, 0.5)
    assert late.faults[-1].kind == "late_start" and 140 <= late.faults[-1].ping <= 160
    cut = late.faults[-1].params["cut_ns"]
    assert all(r.log_ns >= cut for lst in (late.foa, late.depth, late.gps) for r in lst)
    assert len(d.foa) == n and not d.faults                                  # pure

    jump = fb.time_jump(d, 100, -100.0)
    for a, b in zip(d.foa, jump.foa):
        assert b.stamp_ns - a.stamp_ns == (-100 * fb.NS if a.ping >= 100 else 0)
    t_r = d.foa[100].stamp_ns - 100 * fb.NS
    gps = sorted(r.stamp_ns for r in jump.gps if r.clock_offset_ns)
    assert gps[0] < t_r < gps[-1]                                            # bracketed on the new clock
    assert jump.faults[-1].stamp_ns == t_r and jump.faults[-1].ping == 100
    assert [r.log_ns for r in jump.foa] == [r.log_ns for r in d.foa]         # recorder's clock kept
    both = fb.time_jump(d, 100, -100.0, shift_log=True)
    assert all(r.log_ns == r.stamp_ns for r in both.foa)

    g = fb.gap(d, 120)
    assert g.foa[120].stamp_ns - g.foa[119].stamp_ns > 3600 * fb.NS
    assert all(r.log_ns == r.stamp_ns for r in g.foa)

    bu = fb.burst(d, 150, n=3000, duration_s=3.0)
    bogus = [r for r in bu.foa if r.ping < 0]
    assert len(bogus) == 3000 and len(bu.foa) == n + 3000
    start = d.foa[150].stamp_ns
    assert all(start <= r.stamp_ns <= start + 3 * fb.NS for r in bogus)
    assert all(abs(r.frequency / d.scenario.carrier_frequency - 1) <= 0.01 for r in bogus)
    assert len({r.ping_sequence for r in bogus}) > 2900
    assert [r.log_ns for r in bu.foa] == sorted(r.log_ns for r in bu.foa)

    fu = fb.future_stamp(d, 200)
    assert fu.foa[200].stamp_ns == fb.Y2038_NS and fu.foa[200].log_ns == d.foa[200].log_ns
    assert sum(r.stamp_ns != q.stamp_ns for r, q in zip(fu.foa, d.foa)) == 1

    sw = fb.swap_pairs(d, 200, 220)
    for k in range(200, 220, 2):
        assert sw.foa[k].stamp_ns == d.foa[k + 1].stamp_ns and sw.foa[k + 1].stamp_ns == d.foa[k].stamp_ns
    assert [r.log_ns for r in sw.foa] == [r.log_ns for r in d.foa]
    assert sw.foa[199] == d.foa[199] and sw.foa[220] == d.foa[220]


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_bag_readable_with_types_and_counts(tmp_path, storage):
    from rosbags.highlevel import AnyReader

    d = fb.generate(fb.ForeignScenario(geometry="circle", n_pings=40, seed=7))
    jumped = fb.time_jump(d, 20)
    counts = fb.write_bag(tmp_path / "bag", d, storage=storage, faults=[lambda x: fb.time_jump(x, 20)])
    assert counts["/usv/acoustic/foa"] == 40 and counts["/sim/auv/ground_truth"] == 40
    assert counts["/usv/acoustic/depth"] == len(d.depth) and counts["/usv/gps/fix"] == len(d.gps)
    want = {"/usv/acoustic/foa": "foa_interfaces/msg/FoaMeasurement",
            "/usv/acoustic/depth": "foa_interfaces/msg/DepthReport",
            "/usv/gps/fix": "sensor_msgs/msg/NavSatFix",
            "/usv/gps/vel": "geometry_msgs/msg/TwistWithCovarianceStamped",
            "/sim/auv/ground_truth": "nav_msgs/msg/Odometry", "/usv/operator_note": "std_msgs/msg/String"}
    seen = {}
    with AnyReader([tmp_path / "bag"], default_typestore=fb._store()) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == want
        for conn, log_ns, raw in reader.messages():
            m = reader.deserialize(raw, conn.msgtype)
            seen.setdefault(conn.topic, []).append((log_ns, m))
    assert {t: len(v) for t, v in seen.items()} == counts
    foas = seen["/usv/acoustic/foa"]
    assert [m.ping_sequence for _, m in foas] == list(range(40))            # played in arrival order
    assert all(m.header.stamp.sec * fb.NS + m.header.stamp.nanosec == r.stamp_ns for (_, m), r in zip(foas, jumped.foa))
    fix = seen["/usv/gps/fix"][0][1]
    assert fix.position_covariance_type == 2 and fix.position_covariance[0] == pytest.approx(2.25)
    assert fix.latitude < 0 and fix.longitude > 150
    vel = seen["/usv/gps/vel"][0][1]
    assert vel.header.frame_id == "enu" and vel.twist.covariance[0] == pytest.approx(0.0025)
    odo = seen["/sim/auv/ground_truth"][20][1]       # ping 20: the first after the -100 s jump
    assert odo.header.frame_id == "enu" and odo.child_frame_id == "auv"
    assert odo.header.stamp.sec * fb.NS + odo.header.stamp.nanosec == jumped.foa[20].stamp_ns
    p, v = d.truth.auv_pos_recv[20], d.truth.auv_vel_recv[20]
    assert [odo.pose.pose.position.x, odo.pose.pose.position.y, odo.pose.pose.position.z] == pytest.approx(p)
    yaw = 2 * math.atan2(odo.pose.pose.orientation.z, odo.pose.pose.orientation.w)
    b = odo.twist.twist.linear                            # REP-105: twist in the child frame
    assert [math.cos(yaw) * b.x - math.sin(yaw) * b.y, math.sin(yaw) * b.x + math.cos(yaw) * b.y, b.z] == \
        pytest.approx(v, abs=1e-9)


def _write_csv(path, stamps_ns, status, p, v, std):
    with open(path, "w") as fh:
        fh.write(",".join(CSV_COLUMNS) + "\n")
        for i, ns in enumerate(stamps_ns):
            row = [f"{ns // fb.NS}.{ns % fb.NS:09d}", str(status[i]), *(repr(float(x)) for x in p[i]), *(repr(float(x)) for x in v[i]),
                   *(repr(float(x)) for x in std[i]), "-1", "-1", "-1", "8", "1", "0.5"]
            fh.write(",".join(row) + "\n")


def test_evaluate_on_a_synthetic_estimate_stream(tmp_path, weave):
    d = fb.time_jump(weave, 200, -100.0)
    rng = np.random.default_rng(0)
    recs = [r for r in d.foa if r.ping >= 30]
    t_true = np.array([weave.truth.t_recv[r.ping] for r in recs])
    p, v = weave.auv_state(t_true)
    err = rng.normal(0, 2.0, p.shape)
    std = np.full((len(recs), 6), 2.0)
    status = [1] * len(recs)
    _write_csv(tmp_path / "estimates.csv", [r.stamp_ns for r in recs], status, p + err, v, std)
    out = fb.evaluate(tmp_path / "estimates.csv", d, estimates_bag=None)
    assert out["first_estimate_ping"] == 30 and out["statuses"] == {"tracking": len(recs)}
    assert out["rmse_3d"] == pytest.approx(2.0 * math.sqrt(3), rel=0.15)
    assert out["nees_diag_3dof"] == pytest.approx(3.0, rel=0.25)
    assert out["inside_3sigma_box"] > 0.95
    assert out["fault_ping"] == 200 and out["first_estimate_ping_after_fault"] == 200
    assert out["rmse_over_pcrlb"] > 0


def test_default_geometries_are_fore_aft_observable_and_constant_offset_is_not():
    for g in fb.GEOMETRIES:
        d = fb.generate(fb.ForeignScenario(geometry=g, n_pings=200, seed=3))
        chi2, _ = fb.fore_aft_mirror_chi2(d, offsets=np.arange(-150.0, 150.1, 5.0))
        assert chi2 > 25.0, g
    # a weave at a constant along-track offset a: the mirror at 2a is indistinguishable
    d = fb.generate(fb.ForeignScenario(geometry="weave_ahead", n_pings=100, weave_along_amplitude=0.0))
    chi2, offset = fb.fore_aft_mirror_chi2(d, offsets=np.arange(-150.0, 150.1, 5.0))
    assert chi2 < 1e-3 and offset == pytest.approx(120.0)

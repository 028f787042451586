#!/usr/bin/env python3
"""A second independent third-party FOA bag generator + evaluator, written by a reviewer who
had not seen tests/foreign_bags.py (nor the simulators); kept as found, used by
tests/test_estimator_known_limits.py for a geometry the estimator still gets wrong.

Physics: AUV straight line at constant velocity; ping emitted at t_e from p_u(t_e), received at
t_r solving t_r = t_e + |p_s(t_r) - p_u(t_e)| / c; FOA = f0 (c - v_s(t_r).e)/(c - v_u.e), e unit
vector AUV(t_e) -> USV(t_r). Acoustic noise small (reported in frequency_variance); GPS position
(1.5 m) and velocity (0.05 m/s) noise on the GPS messages, with covariances.

  gen:  python review_generator.py gen OUT_BAG [--gps-rate 1] [--ping 2.0] [--pattern zigzag|circle]
          [--fvar-zero] [--nan-foa K] [--nan-gps K] [--foa-topic T] [--seed S] [--duration D]
  eval: python review_generator.py eval OUT_BAG ESTIMATES_CSV [--frame-datum lat,lon,alt]
"""
import argparse
import json
import math
import pathlib
import sys
import time

import numpy as np
import pymap3d

C = 1500.0
F0 = 11500.0
DATUM = (69.65, 18.95, 0.0)          # off Tromso, Norway
AUV_P0 = np.array([30.0, -40.0, -60.0])
AUV_HEAD = math.radians(20.0)        # course, CCW from east
AUV_V = 1.2 * np.array([math.cos(AUV_HEAD), math.sin(AUV_HEAD), 0.0])


def auv(t):
    return AUV_P0 + AUV_V * t, AUV_V.copy()


def usv(t, pattern):
    pa, va = auv(t)
    if pattern == "circle":          # circle of radius 70 m around a point 60 m east of the moving AUV
        r, w = 70.0, 2.0 / 70.0
        p = pa + np.array([60.0 + r * math.cos(w * t + 2.0), r * math.sin(w * t + 2.0), 0.0])
        v = va + np.array([-r * w * math.sin(w * t + 2.0), r * w * math.cos(w * t + 2.0), 0.0])
    else:                            # zig-zag, +-50 deg about the AUV's course, 2 m/s, 40 s legs
        # integrate analytically: heading switches every 40 s
        sp, leg, ang = 2.0, 40.0, math.radians(50.0)
        p = np.array([0.0, 20.0, 0.0])
        tt = 0.0
        while tt < t:
            dt = min(leg, t - tt)
            k = int(tt // leg)
            h = AUV_HEAD + (ang if k % 2 == 0 else -ang)
            p = p + sp * dt * np.array([math.cos(h), math.sin(h), 0.0])
            tt += dt
        k = int(t // leg)
        h = AUV_HEAD + (ang if k % 2 == 0 else -ang)
        v = sp * np.array([math.cos(h), math.sin(h), 0.0])
    p[2] = 0.0
    return p, v


def gen(a):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from foa_bringup.bags import typestore
    ts = typestore()
    T = ts.types
    rng = np.random.default_rng(a.seed)
    epoch = float(int(time.time()))
    lat0, lon0, h0 = a.datum
    out = pathlib.Path(a.out)
    msgs = []  # (t_rel, topic, msg)

    def hdr(t, frame):
        tt = epoch + t
        s = int(math.floor(tt)); ns = int(round((tt - s) * 1e9))
        if ns >= 1_000_000_000:
            s += 1; ns -= 1_000_000_000
        return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=s, nanosec=ns), frame_id=frame)

    # GPS
    dt_gps = 1.0 / a.gps_rate
    n_gps = int(a.duration / dt_gps) + 1
    sp, sv = a.gps_pos_std, a.gps_vel_std
    for i in range(n_gps):
        t = i * dt_gps
        p, v = usv(t, a.pattern)
        pn = p + rng.normal(0, sp, 3) * np.array([1, 1, 2])
        vn = v + rng.normal(0, sv, 3)
        lat, lon, alt = pymap3d.enu2geodetic(pn[0], pn[1], pn[2], lat0, lon0, h0)
        if a.nan_gps is not None and i == a.nan_gps:
            lat = float("nan")
        st = T["sensor_msgs/msg/NavSatStatus"](status=0, service=1)
        fix = T["sensor_msgs/msg/NavSatFix"](header=hdr(t, "gps"), status=st, latitude=float(lat),
                                             longitude=float(lon), altitude=float(alt),
                                             position_covariance=np.array([max(sp,1e-3)**2, 0, 0, 0, max(sp,1e-3)**2, 0, 0, 0, (2*max(sp,1e-3))**2], float),
                                             position_covariance_type=2)
        cov = np.zeros(36); cov[0] = cov[7] = cov[14] = max(sv, 1e-3)**2; cov[21] = cov[28] = cov[35] = 1e6
        V3 = T["geometry_msgs/msg/Vector3"]
        tw = T["geometry_msgs/msg/Twist"](linear=V3(x=float(vn[0]), y=float(vn[1]), z=float(vn[2])), angular=V3(x=0.0, y=0.0, z=0.0))
        vel = T["geometry_msgs/msg/TwistWithCovarianceStamped"](header=hdr(t, "enu"),
                                                                twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=tw, covariance=cov))
        msgs.append((t, "/usv/gps/fix", fix))
        msgs.append((t, "/usv/gps/vel", vel))

    # pings
    sig_ac = 0.05  # Hz, acoustic
    truth = []
    k = 0
    t_e = 3.0
    seq_d = 0
    while True:
        pu, vu = auv(t_e)
        t_r = t_e + 0.1
        for _ in range(20):
            ps, vs = usv(t_r, a.pattern)
            t_r = t_e + np.linalg.norm(ps - pu) / C
        if t_r > a.duration - 1:
            break
        ps, vs = usv(t_r, a.pattern)
        e = (ps - pu) / np.linalg.norm(ps - pu)
        f = F0 * (C - vs @ e) / (C - vu @ e) + rng.normal(0, sig_ac)
        if a.nan_foa is not None and k == a.nan_foa:
            f = float("nan")
        foa = T["foa_interfaces/msg/FoaMeasurement"](header=hdr(t_r, "hydrophone"), ping_sequence=k,
                                                   carrier_frequency=F0, frequency=float(f),
                                                   frequency_variance=0.0 if a.fvar_zero else sig_ac**2)
        msgs.append((t_r, a.foa_topic, foa))
        truth.append(dict(k=k, t_e=t_e, t_r=t_r, range=float(np.linalg.norm(ps - pu))))
        if rng.random() < 0.8:  # modem delivers 80 %
            d = T["foa_interfaces/msg/DepthReport"](header=hdr(t_e, "auv"), sequence=seq_d,
                                                    depth=float(-pu[2] + rng.normal(0, 0.1)), depth_variance=0.01)
            msgs.append((t_r + 0.3, "/usv/acoustic/depth", d))  # arrives after the ping
        seq_d += 1
        k += 1
        t_e += a.ping + rng.uniform(-0.02, 0.02)

    msgs.sort(key=lambda m: m[0])
    types = {"/usv/gps/fix": "sensor_msgs/msg/NavSatFix", "/usv/gps/vel": "geometry_msgs/msg/TwistWithCovarianceStamped",
             a.foa_topic: "foa_interfaces/msg/FoaMeasurement", "/usv/acoustic/depth": "foa_interfaces/msg/DepthReport"}
    plugin = StoragePlugin.SQLITE3 if a.sqlite else StoragePlugin.MCAP
    with Writer(out, version=9, storage_plugin=plugin) as w:
        conns = {tp: w.add_connection(tp, ty, typestore=ts) for tp, ty in types.items()}
        for t, tp, m in msgs:
            w.write(conns[tp], int(round((epoch + t) * 1e9)), ts.serialize_cdr(m, types[tp]))
    (out.parent / (out.name + "_truth.json")).write_text(json.dumps(dict(epoch=epoch, pattern=a.pattern, datum=list(a.datum), pings=truth)))
    print(f"wrote {out}: {len(truth)} pings, {n_gps} GPS, epoch {epoch:.0f}, datum {a.datum}")


def evaluate(a):
    import csv
    meta = json.loads((pathlib.Path(a.bag).parent / (pathlib.Path(a.bag).name + "_truth.json")).read_text())
    epoch = meta["epoch"]; lat0, lon0, h0 = meta["datum"]
    rows = list(csv.DictReader(open(a.csv)))
    if not rows:
        print("no estimates"); return
    ping_r = np.array([p["t_r"] for p in meta["pings"]])
    errs, in3, in3_each, st = [], [], [], {}
    for r in rows:
        ts_ = float(r["stamp"]); t = ts_ - epoch
        x = np.array([float(r["x"]), float(r["y"]), float(r["z"])])
        if a.frame_datum:
            fl = [float(v) for v in a.frame_datum.split(",")]
            g = pymap3d.enu2geodetic(*x, *fl)
            x = np.array(pymap3d.geodetic2enu(*g, lat0, lon0, h0))
        pu, vu = auv(t)
        sd = np.array([float(r["std_x"]), float(r["std_y"]), float(r["std_z"])])
        e = x - pu
        errs.append(np.linalg.norm(e[:2]))
        in3_each.append(np.all(np.abs(e) <= 3 * sd))
        in3.append(np.all(np.abs(e[:2]) <= 3 * sd[:2]))
        st[r["status"]] = st.get(r["status"], 0) + 1
    n_first = int(np.argmin(np.abs(ping_r - (float(rows[0]["stamp"]) - epoch))))
    errs = np.array(errs)
    half = len(errs) // 2
    print(f"estimates {len(rows)}, first at ping {n_first} (t={float(rows[0]['stamp'])-epoch:.1f}s of {meta['pings'][-1]['t_r']:.0f}s), status counts {st}")
    print(f"horiz err: first {errs[0]:.1f} m, median {np.median(errs):.2f}, 2nd-half RMSE {np.sqrt(np.mean(errs[half:]**2)):.2f}, final {errs[-1]:.2f} m; last std_x,y {float(rows[-1]['std_x']):.2f},{float(rows[-1]['std_y']):.2f}")
    print(f"fraction with |err| <= 3 sigma on all of x,y,z: {np.mean(in3_each):.3f} (2nd half {np.mean(in3_each[half:]):.3f}); x,y only {np.mean(in3):.3f} (2nd half {np.mean(in3[half:]):.3f})")


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    sub = ap.add_subparsers(dest="cmd", required=True)
    g = sub.add_parser("gen")
    g.add_argument("out"); g.add_argument("--gps-rate", type=float, default=1.0); g.add_argument("--ping", type=float, default=2.0)
    g.add_argument("--pattern", default="zigzag"); g.add_argument("--fvar-zero", action="store_true")
    g.add_argument("--nan-foa", type=int); g.add_argument("--nan-gps", type=int); g.add_argument("--foa-topic", default="/usv/acoustic/foa")
    g.add_argument("--seed", type=int, default=1); g.add_argument("--duration", type=float, default=600.0)
    g.add_argument("--datum", type=lambda s: tuple(float(v) for v in s.split(",")), default=DATUM)
    g.add_argument("--sqlite", action="store_true")
    g.add_argument("--gps-pos-std", type=float, default=1.5); g.add_argument("--gps-vel-std", type=float, default=0.05)
    e = sub.add_parser("eval")
    e.add_argument("bag"); e.add_argument("csv"); e.add_argument("--frame-datum")
    a = ap.parse_args()
    gen(a) if a.cmd == "gen" else evaluate(a)

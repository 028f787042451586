"""Write a contract-conforming bag the way another tool would: rosbags' own Writer, messages
built from the .msg text (rosbags' typestore), never through rclpy."""

from __future__ import annotations

import numpy as np
import pymap3d
from rosbags.rosbag2 import StoragePlugin, Writer

from foa_bringup.bags import typestore
from scenario import Scenario

DATUM = (36.80, -121.90, 0.0)


def write_bag(path, scenario: Scenario, storage=StoragePlugin.MCAP, extra_topic=True, bulk_bytes=0):
    """Returns {topic: count}. Log times equal header stamps (as a recorder on the USV would).
    bulk_bytes > 0: beside every GPS fix, a message of that many bytes on /extra/bulk (a topic
    the estimator ignores, as big as a camera's), so that rosbags' 1 MiB MCAP chunks hold a few
    hundred pings instead of thousands."""
    foas, depths, truth = scenario.run()
    store = typestore()
    T = store.types
    Time = T["builtin_interfaces/msg/Time"]
    Header = T["std_msgs/msg/Header"]

    def header(t, frame):
        ns = int(round(t * 1e9))
        return Header(stamp=Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000), frame_id=frame), ns

    records = []
    for obs in foas:
        h, ns = header(obs.time, "hydrophone")
        records.append(("/usv/acoustic/foa", "foa_interfaces/msg/FoaMeasurement", ns,
                        T["foa_interfaces/msg/FoaMeasurement"](header=h, ping_sequence=obs.sequence,
                                                               carrier_frequency=obs.carrier_frequency,
                                                               frequency=obs.frequency,
                                                               frequency_variance=obs.variance)))
    for d in depths:
        h, ns = header(d.time, "auv_pressure_sensor")
        records.append(("/usv/acoustic/depth", "foa_interfaces/msg/DepthReport", ns,
                        T["foa_interfaces/msg/DepthReport"](header=h, sequence=d.sequence, depth=d.depth,
                                                            depth_variance=d.variance)))
    pos_var = max(scenario.gps_position_std, 0.05) ** 2
    vel_var = max(scenario.gps_velocity_std, 0.005) ** 2
    for t, p, v in scenario.gps_samples:
        h, ns = header(t, "gps")
        lat, lon, alt = pymap3d.enu2geodetic(*p, *DATUM)
        status = T["sensor_msgs/msg/NavSatStatus"](status=0, service=1)
        records.append(("/usv/gps/fix", "sensor_msgs/msg/NavSatFix", ns, T["sensor_msgs/msg/NavSatFix"](
            header=h, status=status, latitude=float(lat), longitude=float(lon), altitude=float(alt),
            position_covariance=np.diag([pos_var] * 3).ravel(), position_covariance_type=2)))
        h2, _ = header(t, "enu")
        twist = T["geometry_msgs/msg/Twist"](linear=T["geometry_msgs/msg/Vector3"](x=float(v[0]), y=float(v[1]), z=float(v[2])),
                                             angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0))
        cov = np.zeros(36)
        cov[[0, 7, 14]] = vel_var
        cov[[21, 28, 35]] = 1e6
        records.append(("/usv/gps/vel", "geometry_msgs/msg/TwistWithCovarianceStamped", ns,
                        T["geometry_msgs/msg/TwistWithCovarianceStamped"](
                            header=h2, twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=cov))))
        if bulk_bytes:
            records.append(("/extra/bulk", "std_msgs/msg/String", ns, T["std_msgs/msg/String"](data="x" * bulk_bytes)))
    if extra_topic:
        records.append(("/extra/chatter", "std_msgs/msg/String", 1, T["std_msgs/msg/String"](data="hello")))
    records.sort(key=lambda r: (r[2], r[0]))
    writer = Writer(path, version=9, storage_plugin=storage)
    counts = {}
    with writer:
        connections = {}
        for topic, msgtype, ns, msg in records:
            if topic not in connections:
                connections[topic] = writer.add_connection(topic, msgtype, typestore=store)
            writer.write(connections[topic], ns, store.serialize_cdr(msg, msgtype))
            counts[topic] = counts.get(topic, 0) + 1
    return counts, truth

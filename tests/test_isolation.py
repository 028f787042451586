"""Isolation: every `foa run` / `foa replay` joins a DDS domain of its own whatever
ROS_DOMAIN_ID says, so two runs started together record exactly what each records alone (one
in-process, one as OS processes); a stranger publishing on one of the run's topics in the
run's domain stops the run with exit 2 and a message naming it, at start and mid-run. The
stranger cases run together, each in a domain of its own."""

import os
import subprocess
import time

import pytest

from helpers import bag_messages, canonical_messages

STEPS = 10
TIMEOUT = 240


def _foa_cmd(*args):
    return ["foa", *args]


def _run_args(out, seed, processes):
    return ["run", "--steps", str(STEPS), "--seed", str(seed), "--out", str(out), "--no-progress", "--no-figures",
            *(["--processes"] if processes else [])]


@pytest.fixture(scope="module")
def together_and_alone(tmp_path_factory):
    base = tmp_path_factory.mktemp("isolation")
    # Both runs see the same ROS_DOMAIN_ID (conftest's): without isolation they would share it.
    env = dict(os.environ)
    started = [subprocess.Popen(_foa_cmd(*_run_args(base / name, seed, procs)), env=env, text=True,
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
               for name, seed, procs in (("a_together", 1, False), ("b_together", 2, True))]
    outs = [p.communicate(timeout=TIMEOUT)[0] for p in started]
    # (exit 3: a run this short may make no estimate; that is not what is tested here)
    for proc, out in zip(started, outs):
        assert proc.returncode in (0, 3), out
    for name, seed, procs in (("a_alone", 1, False), ("b_alone", 2, True)):
        alone = subprocess.run(_foa_cmd(*_run_args(base / name, seed, procs)), capture_output=True, text=True,
                               timeout=TIMEOUT, env=env)
        assert alone.returncode in (0, 3), alone.stdout + alone.stderr
    return base, outs


@pytest.mark.parametrize("name", ["a", "b"])
def test_two_runs_started_together_record_what_each_records_alone(together_and_alone, name):
    base, _ = together_and_alone
    together = canonical_messages(bag_messages(base / f"{name}_together" / "bag"))
    alone = canonical_messages(bag_messages(base / f"{name}_alone" / "bag"))
    assert len(alone) > 10 * STEPS
    assert together == alone


def test_runs_started_together_chose_different_domains(together_and_alone):
    _, outs = together_and_alone
    domains = []
    for out in outs:
        line = next(line for line in out.splitlines() if "DDS domain" in line)
        domains.append(int(line.split("DDS domain")[1].split()[0].strip(":,;()")))
    assert domains[0] != domains[1]
    assert all(d != int(os.environ["ROS_DOMAIN_ID"]) for d in domains)


class Stranger:
    """A node this run did not start, publishing on one of its topics, in its domain."""

    def __init__(self, domain_id, topic="/usv/acoustic/foa", name="intruder"):
        import rclpy
        from rclpy.context import Context

        from foa_common.qos import SENSOR_QOS
        from foa_interfaces.msg import FoaMeasurement

        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(name, context=self.context)
        self.pub = self.node.create_publisher(FoaMeasurement, topic, SENSOR_QOS)

    def close(self):
        import rclpy

        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        self.context.destroy()


def _free_domains(n):
    """n distinct free domain ids (foa takes each one's lock itself with --domain-id)."""
    from foa_common.isolation import lease_domain

    leases = [lease_domain() for _ in range(n)]
    for lease in leases:
        lease.release()
    return [lease.domain_id for lease in leases]


MID_RUN = [
    (False, "intruder", "/usv/acoustic/foa"),
    (True, "intruder", "/usv/acoustic/foa"),
    (True, "auv_sim", "/sim/auv/ground_truth"),     # one of the run's own names, from another process
]


@pytest.fixture(scope="module")
def strangers(together_and_alone, tmp_path_factory):
    """Every stranger case at once, each in a DDS domain of its own: {case: (exit code, stdout,
    stderr)}, with case "before" (a run started where a stranger already is), "replay" (the same
    for a replay of a_alone's bag) and each MID_RUN (processes, name, topic): a long run that a
    stranger joins 2 s after its bag has begun; for those also "alive at <case>": whether the
    run was still going when the stranger came."""
    base, _ = together_and_alone
    work = tmp_path_factory.mktemp("strangers")
    cases = ["before", "replay", *MID_RUN]
    domains = dict(zip(cases, _free_domains(len(cases))))
    commands = {
        "before": _foa_cmd(*_run_args(work / "before", 0, False)),
        "replay": _foa_cmd("replay", str(base / "a_alone" / "bag"), "--out", str(work / "replay"), "--no-progress"),
    }
    for i, case in enumerate(MID_RUN):
        commands[case] = _foa_cmd("run", "--steps", "100000", "--out", str(work / f"mid{i}"), "--no-progress",
                                  "--no-figures", *(["--processes"] if case[0] else []))
    runs = {case: work / f"mid{i}" for i, case in enumerate(MID_RUN)}
    present, procs, logs, began, out = [], {}, {}, {}, {}
    try:
        for case in ("before", "replay"):
            present.append(Stranger(domains[case]))
        for i, case in enumerate(cases):
            logs[case] = (open(work / f"{i}.out", "w+"), open(work / f"{i}.err", "w+"))
            procs[case] = subprocess.Popen([*commands[case], "--domain-id", str(domains[case])], text=True,
                                           stdout=logs[case][0], stderr=logs[case][1])
        deadline = time.monotonic() + 90
        while any(proc.poll() is None for proc in procs.values()):
            assert time.monotonic() < deadline + 60, "a stranger case did not end"
            for case, run in runs.items():
                if case in began:
                    if began[case] is not True and time.monotonic() - began[case] >= 2.0:    # well into the run
                        out[f"alive at {case}"] = procs[case].poll() is None
                        present.append(Stranger(domains[case], case[2], case[1]))
                        began[case] = True
                    continue
                mcap_file = run / "bag" / "bag.mcap"
                if mcap_file.exists() and mcap_file.stat().st_size > 0 and (run / "config.yaml").exists():
                    began[case] = time.monotonic()
                else:
                    assert procs[case].poll() is None, f"{case}: the run ended before it began"
                    assert time.monotonic() < deadline, f"{case}: the run never started"
            time.sleep(0.1)
        for case, proc in procs.items():
            logs[case][0].seek(0)
            logs[case][1].seek(0)
            out[case] = (proc.returncode, logs[case][0].read(), logs[case][1].read())
        return out
    finally:
        for proc in procs.values():
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        for fo, fe in logs.values():
            fo.close()
            fe.close()
        for stranger in present:
            stranger.close()


def test_a_stranger_already_there_is_refused_before_the_run(strangers):
    returncode, stdout, stderr = strangers["before"]
    assert returncode == 2, stdout + stderr
    assert "stranger" in stderr and "/usv/acoustic/foa" in stderr and "intruder" in stderr
    assert "Traceback" not in stderr


@pytest.mark.parametrize("processes, name, topic", MID_RUN)
def test_a_stranger_appearing_mid_run_stops_it(strangers, processes, name, topic):
    case = (processes, name, topic)
    assert strangers[f"alive at {case}"]
    returncode, out, err = strangers[case]
    assert returncode == 2, out + err
    assert "stranger" in err and topic in err and name in err and "Traceback" not in err


def test_replay_refuses_a_stranger(strangers):
    returncode, stdout, stderr = strangers["replay"]
    assert returncode == 2, stdout + stderr
    assert "stranger" in stderr and "intruder" in stderr and "Traceback" not in stderr

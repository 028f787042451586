"""Isolation: every `foa run` / `foa replay` joins a DDS domain of its own whatever
ROS_DOMAIN_ID says, so two runs started together record exactly what each records alone (one
in-process, one as OS processes); a stranger publishing on one of the run's topics in the
run's domain stops the run with exit 2 and a message naming it, at start and mid-run."""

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


def _free_domain():
    from foa_common.isolation import lease_domain

    lease = lease_domain()
    lease.release()          # foa takes the lock itself with --domain-id
    return lease.domain_id


def test_a_stranger_already_there_is_refused_before_the_run(tmp_path):
    domain = _free_domain()
    stranger = Stranger(domain)
    try:
        out = subprocess.run(_foa_cmd(*_run_args(tmp_path / "r", 0, False), "--domain-id", str(domain)),
                             capture_output=True, text=True, timeout=TIMEOUT)
    finally:
        stranger.close()
    assert out.returncode == 2, out.stdout + out.stderr
    assert "stranger" in out.stderr and "/usv/acoustic/foa" in out.stderr and "intruder" in out.stderr
    assert "Traceback" not in out.stderr


@pytest.mark.parametrize("processes, name, topic", [
    (False, "intruder", "/usv/acoustic/foa"),
    (True, "intruder", "/usv/acoustic/foa"),
    (True, "auv_sim", "/sim/auv/ground_truth"),     # one of the run's own names, from another process
])
def test_a_stranger_appearing_mid_run_stops_it(tmp_path, processes, name, topic):
    domain = _free_domain()
    run = tmp_path / "r"
    proc = subprocess.Popen(_foa_cmd("run", "--steps", "100000", "--out", str(run), "--no-progress", "--no-figures",
                                     "--domain-id", str(domain), *(["--processes"] if processes else [])),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    stranger = None
    try:
        mcap_file = run / "bag" / "bag.mcap"
        deadline = time.monotonic() + 90
        while not (mcap_file.exists() and mcap_file.stat().st_size > 0 and (run / "config.yaml").exists()):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "the run never started"
            time.sleep(0.1)
        time.sleep(2.0)      # well into the run
        assert proc.poll() is None
        stranger = Stranger(domain, topic, name)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        if stranger is not None:
            stranger.close()
    assert proc.returncode == 2, out + err
    assert "stranger" in err and topic in err and name in err and "Traceback" not in err


def test_replay_refuses_a_stranger(together_and_alone, tmp_path):
    base, _ = together_and_alone
    domain = _free_domain()
    stranger = Stranger(domain)
    try:
        out = subprocess.run(_foa_cmd("replay", str(base / "a_alone" / "bag"), "--out", str(tmp_path / "rep"),
                                      "--no-progress", "--domain-id", str(domain)),
                             capture_output=True, text=True, timeout=TIMEOUT)
    finally:
        stranger.close()
    assert out.returncode == 2, out.stdout + out.stderr
    assert "stranger" in out.stderr and "intruder" in out.stderr and "Traceback" not in out.stderr

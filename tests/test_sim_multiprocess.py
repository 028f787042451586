"""Every node as its own OS process (the installed executables, as `ros2 run` starts them),
on loopback in this test run's domain: the same messages as the in-process run."""

import time

from rclpy.executors import SingleThreadedExecutor

from sim_graph import Recorder, run_inprocess, start_processes, stop_processes

STEPS = 30
T0 = 3.0
SEEDS = {"auv": {"seed": 11, "case": "case4"}, "usv": {"seed": 12}}


def test_multiprocess_run_equals_inprocess_run(ros_context):
    recorder = Recorder(step_period=T0, context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(recorder)
    processes = start_processes(STEPS, T0, auv=SEEDS["auv"], usv=SEEDS["usv"])
    outputs = None
    try:
        deadline = time.monotonic() + 120.0
        while recorder.lockstep.steps_done <= STEPS:
            for proc in processes:
                if proc.poll() not in (None, 0):
                    raise AssertionError(f"{proc.args[0]} exited with {proc.returncode}")
            if time.monotonic() > deadline:
                raise AssertionError(f"multi-process run stalled at recorder step {recorder.lockstep.steps_done}")
            executor.spin_once(timeout_sec=0.05)
        clock = processes[0]
        clock.wait(timeout=30)
        assert clock.returncode == 0
    except AssertionError as exc:
        outputs = stop_processes(processes)
        ls = recorder.lockstep
        state = f"pending {list(ls._pending)} acks {dict(ls._acks)} inputs {ls._inputs} last {ls._last_step}"
        raise AssertionError(f"{exc}\n{state}\n--- process output ---\n" + "\n".join(outputs)) from exc
    finally:
        if outputs is None:
            outputs = stop_processes(processes)
        executor.shutdown()
        recorder.destroy_node()
    assert "simulation finished" in outputs[0]
    separate = recorder.payloads()
    together, _ = run_inprocess(ros_context, STEPS, T0, auv=SEEDS["auv"], usv=SEEDS["usv"])
    together = together.payloads()
    for topic in together:
        assert len(separate[topic]) == len(together[topic]), topic
        assert separate[topic] == together[topic], f"{topic} differs between process layouts"

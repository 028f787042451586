"""Shared test set-up: the built workspace, a private DDS domain on loopback, and a fresh
rclpy context per ROS test.

The suite runs against the colcon install space (ros2_ws/install), never against source paths
patched in by hand: run it through `make test`, or `source ros2_ws/env.sh` first.
"""

import os
import pathlib

import pytest

REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]
INSTALL_SPACE = REPO_ROOT / "ros2_ws" / "install"

# DDS stays on loopback, in a domain of this test run's own (bag-free tests may run beside
# other ROS processes on the machine).
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"


_LEASES = []


def _test_domain_id() -> int:
    """This test process's domain: with FOA_TEST_DOMAIN_ID=N, N + the pytest-xdist worker's
    index (gwK: N + K); else a free domain leased as `foa run` leases one (foa_common.isolation:
    no DDS participant on this host uses it, and a lock file holds it while this process lives),
    so that two workers, or two test runs started together, never meet on one domain (a
    replay's /clock in another's lockstep run). ROS_DOMAIN_ID is not read: tests pick their own."""
    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
    index = int(worker[2:]) if worker[2:].isdigit() else 0
    explicit = os.environ.get("FOA_TEST_DOMAIN_ID")
    if explicit:
        return 1 + (int(explicit) - 1 + index) % 100
    try:
        from foa_common.isolation import lease_domain
    except ImportError:     # the workspace is not sourced: pytest_sessionstart says so
        return 1 + (os.getpid() + index) % 100
    lease = lease_domain()
    _LEASES.append(lease)
    return lease.domain_id


os.environ["ROS_DOMAIN_ID"] = str(_test_domain_id())
TEST_DOMAIN_ID = int(os.environ["ROS_DOMAIN_ID"])


# The modules that take longest (tens of seconds down to a few each, measured with
# --durations=0), longest first. pytest-xdist hands whole modules (pytest.ini: --dist loadfile)
# to the workers in collection order: started first, they keep both workers busy to the end
# instead of leaving one alone with a long module last.
LONG_MODULES = ("test_estimator_foreign", "test_run_command", "test_isolation", "test_sweep", "test_kill",
                "test_replay", "test_bad_input", "test_readme", "test_usv_disturbance", "test_estimator_imm",
                "test_foxglove_view", "test_bag_info", "test_workspace_setup", "test_estimator_depth_clock",
                "test_bag_repair", "test_fast_path", "test_estimator_bad_input", "test_closed_loop_stays_with_auv",
                "test_estimator_batch_check", "test_estimator_consistency", "test_param_syntax", "test_node_help",
                "test_jacobians", "test_estimator_turn_fit", "test_sim_parameters", "test_sim_multiprocess",
                "test_estimator_convergence", "test_estimator_known_limits", "test_closed_loop_turning")


def pytest_collection_modifyitems(session, config, items):
    rank = {name: i for i, name in enumerate(LONG_MODULES)}
    items.sort(key=lambda item: rank.get(item.path.stem, len(rank)))     # stable: the rest keep their order


def pytest_sessionstart(session):
    try:
        import foa_estimator
        import foa_interfaces.msg  # noqa: F401
    except ImportError as exc:  # pragma: no cover - environment problem, not a test
        raise pytest.UsageError(
            f"the workspace is not on the path ({exc}); run `make test`, or `scripts/setup.sh` "
            "then `source ros2_ws/env.sh`") from exc
    origin = pathlib.Path(foa_estimator.__file__).resolve()
    if INSTALL_SPACE.resolve() not in origin.parents:
        raise pytest.UsageError(
            f"foa_estimator is imported from {origin}, not from the built workspace "
            f"{INSTALL_SPACE}; source ros2_ws/env.sh (tests run against the install space)")


@pytest.fixture
def ros_context():
    """A fresh, initialised rclpy Context for one test, shut down afterwards."""
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context, domain_id=TEST_DOMAIN_ID)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)
        # Destroying the context ends its DDS participant at once, so that its readers do not
        # linger in the graph and count as matched subscribers in the next test.
        context.destroy()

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


def _test_domain_id() -> int:
    """This test process's domain: FOA_TEST_DOMAIN_ID, else ROS_DOMAIN_ID, else one from the
    pid, chosen once by the first process (pytest-xdist's controller) and handed to its workers
    in _FOA_TEST_BASE_DOMAIN; worker gwN takes base + N, so that two workers' graphs (a replay's
    /clock, a simulator's ticks) never meet."""
    base = os.environ.get("_FOA_TEST_BASE_DOMAIN") or os.environ.get("FOA_TEST_DOMAIN_ID") \
        or os.environ.get("ROS_DOMAIN_ID") or str(1 + os.getpid() % 100)
    os.environ["_FOA_TEST_BASE_DOMAIN"] = base
    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
    index = int(worker[2:]) if worker[2:].isdigit() else 0
    return 1 + (int(base) - 1 + index) % 100


os.environ["ROS_DOMAIN_ID"] = str(_test_domain_id())
TEST_DOMAIN_ID = int(os.environ["ROS_DOMAIN_ID"])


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

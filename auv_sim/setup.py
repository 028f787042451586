"""ament_python build of auv_sim."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "auv_sim"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="FOA navigation maintainers",
    maintainer_email="maintainers@foa-nav.org",
    description="AUV truth simulator: kinematics with scripted manoeuvre cases, pinger, pressure depth sensor and lossy acoustic modem.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "auv_sim_node = auv_sim.node:main",
        ],
    },
)

"""ament_python build of usv_sim."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "usv_sim"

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
    description="USV simulator: kinematics driven by cmd_vel, wave heave, GPS, and the truth acoustic channel at the hydrophone.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "usv_sim_node = usv_sim.node:main",
        ],
    },
)

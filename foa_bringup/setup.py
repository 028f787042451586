"""ament_python build of foa_bringup."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "foa_bringup"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml") + glob("config/*.json")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="FOA navigation maintainers",
    maintainer_email="maintainers@foa-nav.org",
    description="The foa command's runtime: closed-loop runs, recording, replay, repair, live view.",
    license="Apache-2.0",
    entry_points={"console_scripts": ["foa = foa_bringup.cli:main"]},
)

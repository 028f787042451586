"""ament_python build of foa_estimator."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "foa_estimator"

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
    description="The AUV track from FOA, depth and GPS, and estimator_node.",
    license="Apache-2.0",
    entry_points={"console_scripts": ["estimator_node = foa_estimator.node:main"]},
)

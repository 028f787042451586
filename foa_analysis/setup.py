"""ament_python build of foa_analysis."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "foa_analysis"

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
    description="Analysis of FOA runs: metrics, figures, the study's sweeps and the report.",
    license="Apache-2.0",
    # What the `foa` command (foa_bringup) finds of this package: see foa_bringup/plugins.py.
    entry_points={
        "foa.commands": [
            "metrics = foa_analysis.commands:add_metrics",
            "plot = foa_analysis.commands:add_plot",
            "sweep = foa_analysis.commands:add_sweep",
            "report = foa_analysis.commands:add_report",
        ],
        "foa.post_run": ["metrics = foa_analysis.post_run:analyse_run"],
    },
)

"""ament_python build of foa_model."""
from setuptools import find_packages, setup

PACKAGE = "foa_model"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="FOA navigation maintainers",
    maintainer_email="maintainers@foa-nav.org",
    description="The FOA measurement and motion model shared by the estimator and the planner.",
    license="Apache-2.0",
)

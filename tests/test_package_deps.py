"""Every package.xml lists what its code imports (as demo_nodes_py's tests check): each
third-party or ROS module imported under <pkg>/<pkg>/ maps to a dependency key that the
package.xml declares (depend, exec_depend or build_depend); and the workspace packages import
each other one way only (foa_analysis uses foa_bringup, never the reverse)."""

import ast
import re
import sys

import pytest

from conftest import REPO_ROOT

# Python module -> rosdep key, for modules whose key is not their own name.
KEYS = {"numpy": "python3-numpy", "yaml": "python3-yaml", "scipy": "python3-scipy",
        "matplotlib": "python3-matplotlib", "tqdm": "python3-tqdm", "pymap3d": "python3-pymap3d",
        "numba": "python3-numba", "mcap": "python3-mcap", "rosbags": "python3-rosbags", "lz4": "python3-lz4",
        "zstandard": "python3-zstandard", "distributed": "python3-distributed", "foxglove": "python3-foxglove-sdk"}
# Still to be declared by the package's owner (the estimator rewrite is under way); strict: the
# test fails as soon as the package.xml is fixed, so that this entry is removed then.
PENDING = {}

PACKAGES = sorted(p.parent.name for p in REPO_ROOT.glob("*/package.xml"))


def imports(package):
    mods = set()
    for path in (REPO_ROOT / package / package).rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                mods |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                mods.add(node.module.split(".")[0])
    return mods - set(sys.stdlib_module_names) - {package}


def declared(package):
    text = (REPO_ROOT / package / "package.xml").read_text()
    return set(re.findall(r"<(?:depend|exec_depend|build_depend|build_export_depend)>\s*([^<\s]+)\s*</", text))


@pytest.mark.parametrize("package", [
    pytest.param(p, marks=pytest.mark.xfail(strict=True, reason=PENDING[p])) if p in PENDING else p
    for p in PACKAGES])
def test_package_xml_declares_every_import(package):
    missing = sorted(KEYS.get(m, m) for m in imports(package) if KEYS.get(m, m) not in declared(package))
    assert not missing, f"{package}/package.xml does not declare: {missing}"


def test_workspace_packages_import_each_other_without_a_cycle():
    graph = {p: imports(p) & set(PACKAGES) for p in PACKAGES}
    assert "foa_analysis" not in graph["foa_bringup"], "foa_bringup finds foa_analysis through entry points only"

    def cycle_from(package, path):
        if package in path:
            return path[path.index(package):] + [package]
        for dep in sorted(graph[package]):
            found = cycle_from(dep, path + [package])
            if found:
                return found
        return None

    cycles = [c for c in (cycle_from(p, []) for p in PACKAGES) if c]
    assert not cycles, f"import cycle between workspace packages: {' -> '.join(cycles[0])}"

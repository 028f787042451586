"""Write each node's documented default parameters file (config/*.yaml) from its spec table.

Run after changing a node's PARAMS: `python scripts/gen_param_yaml.py` (workspace sourced).
`--check` exits 1 if any file differs (used by the tests).
"""

import argparse
import importlib
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
# (module with PARAMS, node name, output file, title)
NODES = [
    ("foa_common.clock_node", "sim_clock", "foa_common/config/sim_clock.yaml", "sim_clock_node: the lockstep simulation clock"),
    ("auv_sim.node", "auv_sim", "auv_sim/config/auv_sim.yaml", "auv_sim_node: AUV truth, pinger, depth sensor, modem"),
    ("usv_sim.node", "usv_sim", "usv_sim/config/usv_sim.yaml", "usv_sim_node: USV truth, GPS, hydrophone (truth channel)"),
    ("foa_estimator.node", "estimator", "foa_estimator/config/estimator.yaml", "estimator_node: the FOA tracker"),
    ("foa_planner.node", "planner", "foa_planner/config/planner.yaml", "planner_node: the USV trajectory planner"),
]


def render():
    from foa_common.params import to_yaml

    for module, node, path, title in NODES:
        yield ROOT / path, to_yaml(node, importlib.import_module(module).PARAMS, title)


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--check", action="store_true", help="only compare, write nothing")
    args = parser.parse_args()
    stale = []
    for path, text in render():
        if path.exists() and path.read_text() == text:
            continue
        stale.append(str(path.relative_to(ROOT)))
        if not args.check:
            path.write_text(text)
    if args.check and stale:
        print("stale parameter files: " + ", ".join(stale))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())

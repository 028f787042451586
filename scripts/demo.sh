#!/usr/bin/env bash
# The main job: the closed-loop simulation (Case 1, optimized trajectory, seed 0, config
# defaults), recorded to an MCAP bag, with metrics and figures, in runs/demo-TIMESTAMP/.
# Extra arguments go to `foa run` (e.g. scripts/demo.sh --case case4 --mode linear_follow).
set -euo pipefail
out="runs/demo-$(date +%Y%m%d-%H%M%S)"
foa run --out "$out" "$@"
echo "figures: $out/figures/plan_view.png  $out/figures/errors.png  $out/figures/planner_costs.png"
echo "bag:     $out/bag  (foa metrics $out/bag; foa replay $out/bag --out $out/replay)"

#!/usr/bin/env bash
# The study behind docs/results.md: the full default sweep (resumable: re-running skips the
# runs already in study/runs.csv), the report, and the default run whose figure the README shows.
set -euo pipefail
workers="${WORKERS:-2}"
foa sweep --out study --workers "$workers"
foa report study --out docs/results.md
rm -rf study/default_run
foa run --out study/default_run --no-progress
mkdir -p docs/figures
cp study/default_run/figures/plan_view.png docs/figures/default_run_plan_view.png
cp study/default_run/figures/errors.png docs/figures/default_run_errors.png
cp study/default_run/metrics.yaml docs/default_run_metrics.yaml

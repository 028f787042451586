#!/usr/bin/env bash
# The hash of what a workspace build is made from: requirements.txt and every file under
# ros2_ws/src. scripts/setup.sh stamps each build with it; tests/test_workspace_setup.py
# compares it with the stamp (a source added, edited or deleted since the build shows).
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
{ sha256sum "$ROOT/requirements.txt" | awk '{print $1}'
  cd "$ROOT/ros2_ws/src" && find -L . -type f ! -path '*/__pycache__/*' ! -name '*.pyc' ! -path '*.egg-info/*' -print0 \
    | LC_ALL=C sort -z | xargs -0 sha256sum; } | sha256sum | awk '{print $1}'

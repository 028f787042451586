#!/usr/bin/env bash
# The main job. Until the closed loop (`foa run`) lands, it says so and exits with an error.
set -euo pipefail
echo "[demo] the closed-loop run (foa run) is not built yet; see README 'Status'." >&2
exit 2

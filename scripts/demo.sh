#!/usr/bin/env bash
# Set everything up, then run the main job: rehab demo (therapist video -> DMP -> safe simulated sessions -> report).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export MUJOCO_GL="${MUJOCO_GL:-egl}"
exec .venv/bin/rehab demo --out "${1:-demo-out}"

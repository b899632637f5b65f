#!/usr/bin/env bash
# Set everything up, then run the main job: rehab demo (therapist video -> DMP -> safe simulated sessions -> report).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export MUJOCO_GL="${MUJOCO_GL:-egl}"
# --force: a second run replaces the outputs; demo-out/sessions.sqlite3 keeps every run's sessions
exec .venv/bin/rehab demo --force --out "${1:-demo-out}"

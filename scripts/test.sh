#!/usr/bin/env bash
# Set everything up, then run the whole test suite (slow tests included).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export MUJOCO_GL="${MUJOCO_GL:-egl}"
export REHAB_NO_SKIP="${REHAB_NO_SKIP:-1}"
exec .venv/bin/python -m pytest -q "$@"

#!/usr/bin/env bash
# Set everything up, check format, lint and types, then run the whole test suite (slow tests included).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
# kept by machines (docs/architecture.md): a finding fails the build before any test runs
.venv/bin/ruff format --check src tests scripts
.venv/bin/ruff check src tests scripts
.venv/bin/mypy
export MUJOCO_GL="${MUJOCO_GL:-egl}"
export REHAB_NO_SKIP="${REHAB_NO_SKIP:-1}"
exec .venv/bin/python -m pytest -q "$@"

#!/usr/bin/env bash
# The whole check: style (ruff) and the test suite. Makes the venv on a fresh machine.
set -euo pipefail
source "$(dirname "$0")/_venv.sh"
echo "== ruff"
ruff check .
ruff format --check .
echo "== pytest"
export MPLBACKEND=Agg
# both cores (pytest-xdist), a test module to a worker so that its fixtures are made once;
# HMSPIPE_TEST_WORKERS=0 runs in one process
python -m pytest -q -n "${HMSPIPE_TEST_WORKERS:-2}" --dist loadscope "$@"

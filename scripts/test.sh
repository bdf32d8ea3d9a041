#!/usr/bin/env bash
# Set up a virtual environment, install bench with its test extras, and run the whole suite
# (slow tests included).  Used by the README quick start and by .ci/run.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip >/dev/null
.venv/bin/python -m pip install -q -e '.[test]'
exec .venv/bin/python -m pytest "$@"

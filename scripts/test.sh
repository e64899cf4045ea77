#!/usr/bin/env bash
# Create a virtual environment, install orienttrack with its test extra (CPU build of torch
# first, so that no multi-GB CUDA build is pulled), and run the default test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m venv .venv
. .venv/bin/activate
python -m pip install -q --upgrade pip
python -m pip install -q torch==2.13.0
python -m pip install -q -e ".[test]"
python -m pytest -q "$@"

#!/usr/bin/env bash
# Build the HTML API reference (pdoc, numpydoc docstrings) and the rendered guides.
# Usage: bash docs/build.sh [OUTPUT_DIR] [--strict]     (default output: docs/_build/html)
set -euo pipefail
cd "$(dirname "$0")/.."
exec python3 docs/build.py "$@"

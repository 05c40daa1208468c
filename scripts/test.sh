#!/usr/bin/env bash
# The README's test command: bring the venv up to date (with the optional Ray extra, which the
# experiment engine tests need), then run the whole test suite.
# Extra arguments go to pytest (e.g. scripts/test.sh -k launcher).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$ROOT/scripts/bootstrap.sh" ray
cd "$ROOT"
exec .venv/bin/python -m pytest test/ -q "$@"

#!/usr/bin/env bash
# The README's test command: bring the venv up to date (with the optional Ray extra, which the
# experiment engine tests need), then run the whole test suite.
# Extra arguments go to pytest (e.g. scripts/test.sh -k launcher).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$ROOT/scripts/bootstrap.sh" ray
# the headless browser of test/test_operator_web.py (Chrome DevTools protocol, no WebDriver)
if ! command -v chromium >/dev/null; then
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
fi
cd "$ROOT"
exec .venv/bin/python -m pytest test/ -q "$@"

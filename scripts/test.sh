#!/usr/bin/env bash
# The README's test command: bring the venv up to date (with the optional Ray extra, which the
# experiment engine tests need; a no-op of a fraction of a second when nothing changed), then
# run the whole test suite (docs/testing.md: what each tier costs and when to run which).
#   scripts/test.sh             everything (CI calls this)
#   scripts/test.sh --quick     the quick tier, before each commit: no slow test, and of the
#                               tests that start node processes only those marked quick
# Both run in two test processes (pytest-xdist; LIGHTPLACE_TEST_WORKERS=N for N, 0 for none):
# most graph tests wait on their nodes, so two share two cores well; the tests that share an
# expensive module fixture carry one xdist_group and run in one process.
# Further arguments go to pytest (e.g. scripts/test.sh -k launcher, scripts/test.sh --quick -x).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
tier=()
if [[ "${1:-}" == "--quick" ]]; then
    tier=(-m "not slow and (not graph or quick)")    # the markers: pytest.ini
    shift
fi
"$ROOT/scripts/bootstrap.sh" ray
# the headless browser of test/test_operator_web.py (Chrome DevTools protocol, no WebDriver):
# installed when missing where that needs no password (root with apt, as on CI); elsewhere the
# browser test is skipped, saying how to install it (on CI a missing browser fails it instead)
if ! command -v chromium >/dev/null && ! command -v chromium-browser >/dev/null; then
    if [[ "$(id -u)" == 0 ]] && command -v apt-get >/dev/null; then
        apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
    else
        echo "test: no chromium, so test/test_operator_web.py's browser test is skipped" \
             "(install it: sudo apt-get install chromium)" >&2
    fi
fi
cd "$ROOT"
workers=(-n "${LIGHTPLACE_TEST_WORKERS:-2}" --dist loadgroup)
exec .venv/bin/python -m pytest test/ -q "${workers[@]}" "${tier[@]}" "$@"

#!/usr/bin/env bash
# The full test run (the README's test command; CI runs it through .ci/run).
# Sets up what the tests need beyond cargo, then runs `cargo test`:
#  - the OpenEXR Python bindings (an EXR reader independent of the `exr` crate we write
#    with), in a virtual environment under target/; with BAKE_REQUIRE_PEERS=1 the test
#    that uses them fails instead of skipping.
set -euo pipefail
cd "$(dirname "$0")/.."
venv=target/test-venv
if ! "$venv/bin/python" -c "import OpenEXR, numpy" 2>/dev/null; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet --disable-pip-version-check "OpenEXR==3.5.3" "numpy<3"
fi
export BAKE_PYTHON="$PWD/$venv/bin/python"
export BAKE_REQUIRE_PEERS=1
log=$(mktemp)
cargo test "$@" 2>&1 | tee "$log"
# One plain totals line over all test binaries.
awk '/^test result:/ { for (i = 1; i <= NF; i++) { if ($(i+1) ~ /^passed/) p += $i; if ($(i+1) ~ /^failed/) f += $i } }
     END { printf "totals: %d passed, %d failed\n", p, f }' "$log"
rm -f "$log"

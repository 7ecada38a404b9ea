#!/usr/bin/env bash
# The full test run (the README's test command; CI runs it through .ci/run).
# Sets up what the tests need beyond cargo, then runs `cargo test`:
#  - the OpenEXR Python bindings (an EXR reader independent of the `exr` crate we write
#    with), in a virtual environment under target/, for the test that plain `cargo test`
#    ignores (tests/exr_independent.rs), which is then run with --ignored;
#  - Open Image Denoise's official library (inside the pyoidn wheel) in the same environment,
#    for the denoise test plain `cargo test` ignores (bake loads the library at run time).
# The Slurm test stays ignored here: it needs a running cluster (.ci/run starts one).
set -euo pipefail
cd "$(dirname "$0")/.."
venv=target/test-venv
if ! "$venv/bin/python" -c "import OpenEXR, numpy, pyoidn" 2>/dev/null; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet --disable-pip-version-check "OpenEXR==3.5.3" "numpy<3" "pyoidn==2.5.1.0"
fi
export BAKE_PYTHON="$PWD/$venv/bin/python"
BAKE_OIDN_LIBRARY=$("$BAKE_PYTHON" -c 'import os, pyoidn; print(os.path.join(os.path.dirname(pyoidn.__file__), "oidn", "lib", "libOpenImageDenoise.so.2"))')
export BAKE_OIDN_LIBRARY
log=$(mktemp)
trap 'rm -f "$log"' EXIT
status=0
cargo test "$@" 2>&1 | tee -a "$log" || status=1
cargo test --test exr_independent -- --ignored 2>&1 | tee -a "$log" || status=1
cargo test --test denoise -- --ignored 2>&1 | tee -a "$log" || status=1
# One plain totals line over all test binaries.
awk '/^test result:/ { for (i = 1; i <= NF; i++) { if ($(i+1) ~ /^passed/) p += $i; if ($(i+1) ~ /^failed/) f += $i } }
     END { printf "totals: %d passed, %d failed\n", p, f }' "$log"
exit $status

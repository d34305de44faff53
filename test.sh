#!/usr/bin/env bash
# The test command of the README: the Rust tests of the workspace, then the Python package's
# tests (crates/pistex-py, outside the workspace) in a virtual environment of its own.
#
# The wheel is built with the workspace's dev profile into the workspace's target directory, so
# that it reuses the dependencies `cargo test` compiled. PISTEX_VENV picks the environment's
# folder (default target/pyvenv); PISTEX_SKIP_CARGO_TEST=1 runs the Python part alone.
#
# `./test.sh --quick` runs only the library's unit tests (`cargo test -p pistex --all-features
# --lib`): no integration tests, no Python, nothing from PyPI; a first check of a checkout.
#
# Tests that cannot run here (no GPU adapter, no glTF validator, no browser, no glslang, no
# NumPy) pass as `ok` and append `PACKAGE TEST: REASON` to target/tmp/skipped-tests.txt (the
# integration tests' CARGO_TARGET_TMPDIR); the file is emptied here first and printed at the end
# as `skipped: …` lines. pytest's own skips are in its `-rs` summary.
set -euo pipefail
cd "$(dirname "$0")"
ROOT="$(pwd)"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$ROOT/target}"

SKIPPED="$CARGO_TARGET_DIR/tmp/skipped-tests.txt"
mkdir -p "$(dirname "$SKIPPED")"
: >"$SKIPPED"
report_skips() {
    if [ -s "$SKIPPED" ]; then
        echo "Tests that passed without running their check here (see README, \"Two commands\"):"
        sort -u "$SKIPPED" | sed 's/^/skipped: /'
    fi
}
trap report_skips EXIT

if [ "${1:-}" = --quick ]; then
    cargo test -p pistex --all-features --lib
    exit 0
elif [ $# -gt 0 ]; then
    echo "usage: ./test.sh [--quick]" >&2
    exit 2
fi

# `cargo test` also builds the command-line tool the Python tests compare with, byte for byte, at
# target/debug/pistex. A separate `cargo build -p pistex-cli` would resolve the CLI's features
# alone, not unified with the whole workspace's, and rebuild most of its dependencies.
#
# `--tests` selects every library's and binary's unit tests and the integration tests, not the
# examples (`cargo test` would compile all six at opt-level 2, about 2 CPU-minutes, only to check
# that they compile; `cargo clippy --all-targets` in .ci/run checks them). The doctests follow with
# the same packages and features, so they reuse the libraries already built.
if [ "${PISTEX_SKIP_CARGO_TEST:-0}" != 1 ]; then
    cargo test --workspace --all-features --tests
    cargo test --workspace --all-features --doc
else
    cargo test --workspace --all-features --tests --no-run
fi
export PISTEX_CLI="$CARGO_TARGET_DIR/debug/pistex"

VENV="${PISTEX_VENV:-$CARGO_TARGET_DIR/pyvenv}"
python3 -m venv "$VENV"
# The build backend runs the venv's `maturin`, so the venv comes first on PATH.
export PATH="$VENV/bin:$PATH"
"$VENV/bin/python" -m pip install -q --upgrade pip
"$VENV/bin/python" -m pip install -q maturin numpy pytest pillow matplotlib "dask[array]" distributed zarr
MATURIN_PEP517_ARGS="--profile dev" "$VENV/bin/python" -m pip install -q --no-build-isolation --force-reinstall --no-deps ./crates/pistex-py
"$VENV/bin/python" -m pytest crates/pistex-py/tests -q -rs

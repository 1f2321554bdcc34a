#!/usr/bin/env bash
# The project's one test command (README "Tests"; .ci/run calls exactly this).
#
# 0. A Python venv with the independent readers and writers (Cyclone DDS, mcap,
#    rosbags), pinned in tests/bus/requirements.txt.
# 1. Every unit, property, integration and doc test of the workspace (cargo-nextest where
#    the machine has it, else `cargo test`), including the foreign-file tests that need the venv.
# 2. The multi-process bus tests and the interop checks with independent
#    implementations (Cyclone DDS, the Python mcap reader, rosbags), inside a
#    private network namespace that tests/bus/run.sh creates itself.
set -euo pipefail
cd "$(dirname "$0")/.."

# A clean build gains nothing from incremental compilation, and its caches were 1.5 GB of a
# 5.3 GB target dir (CI's disk is small: one run ran out of space linking). Set
# CARGO_INCREMENTAL=1 to keep them when running this repeatedly while editing.
export CARGO_INCREMENTAL="${CARGO_INCREMENTAL:-0}"

echo "== python venv for the interop checks (.venv, pinned, from PyPI)"
if [[ ! -x .venv/bin/python ]]; then
    python3 -m venv .venv
fi
.venv/bin/pip install -q --disable-pip-version-check -r tests/bus/requirements.txt

# cargo-nextest (on the machine; .config/nextest.toml) runs the tests of every binary side by
# side; `cargo test` runs one binary after another. Doctests are not nextest's: cargo test --doc.
if cargo nextest --version >/dev/null 2>&1; then
    echo "== cargo nextest run --workspace, and the doctests"
    cargo nextest run --workspace --locked
    cargo test --workspace --locked --doc
    echo "== tests that need the venv (#[ignore]d in a plain cargo test)"
    cargo nextest run --workspace --locked --profile venv --run-ignored only -E 'binary(foreign)'
else
    echo "== cargo test --workspace (no cargo-nextest here)"
    cargo test --workspace --locked
    echo "== tests that need the venv (#[ignore]d in a plain cargo test)"
    cargo test --locked --workspace --test foreign -- --ignored
fi

if [[ -f tests/bus/run.sh ]]; then
    echo "== bus and interop tests (private network namespace)"
    bash tests/bus/run.sh
fi

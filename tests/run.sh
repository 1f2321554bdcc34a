#!/usr/bin/env bash
# The project's one test command (README "Tests"; .ci/run calls exactly this).
#
# 0. A Python venv with the independent readers and writers (Cyclone DDS, mcap,
#    rosbags), pinned in tests/bus/requirements.txt.
# 1. Every unit, property and integration test of the workspace (`cargo test`),
#    including the foreign-file tests that need the venv.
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

echo "== cargo test --workspace"
cargo test --workspace --locked

echo "== tests that need the venv (#[ignore]d in a plain cargo test)"
cargo test --locked --workspace --test foreign -- --ignored

if [[ -f tests/bus/run.sh ]]; then
    echo "== bus and interop tests (private network namespace)"
    bash tests/bus/run.sh
fi

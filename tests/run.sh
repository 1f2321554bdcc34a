#!/usr/bin/env bash
# The project's one test command (README "Tests"; .ci/run calls exactly this).
#
# 1. Every unit, property and integration test of the workspace (`cargo test`).
# 2. The multi-process bus tests and the interop checks with independent
#    implementations (Cyclone DDS, the Python mcap reader, rosbags), inside a
#    private network namespace that tests/bus/run.sh creates itself.
set -euo pipefail
cd "$(dirname "$0")/.."

echo "== cargo test --workspace"
cargo test --workspace --locked

if [[ -f tests/bus/run.sh ]]; then
    echo "== bus and interop tests (private network namespace)"
    bash tests/bus/run.sh
fi

#!/usr/bin/env bash
# The project's one test command (README "Tests"; .ci/run calls exactly this).
#
# 0. A Python venv with the independent readers and writers (Cyclone DDS, mcap,
#    rosbags), pinned in tests/bus/requirements.txt.
# 1. Every unit, property, integration and doc test of the workspace (cargo-nextest where
#    the machine has it, else `cargo test`), including the foreign-file tests that need the venv.
# 2. The multi-process bus tests and the interop checks with independent implementations
#    (Cyclone DDS, the Python mcap reader, rosbags), inside a private network namespace that
#    tests/bus/run.sh creates itself; where nextest runs step 1, beside it (below).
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
#
# With nextest, the build of the workspace's tests and the tests themselves (CPU-bound: both
# cores busy for ~3 + ~4.5 min) run in the background beside the first part of the bus tests,
# which mostly wait on real time (500 Hz streams, discovery, restarts, emulated links) and whose
# assertions hold on a saturated machine (the load test runs a demo beside busy loops on every
# core, and the whole of this script has run beside two such loops). What the bus tests need
# (the `slew` binary and the bus crate's `nodes` test binary) is built first. The bus tests'
# second part (slew tune, CPU-bound itself, and the load test with its quiet baseline) starts
# when the workspace's tests are done.
bus_tests() { # bus_tests PART: tests/bus/run.sh --part PART
    echo "== bus and interop tests, part '$1' (private network namespace)"
    bash tests/bus/run.sh --part "$1"
}

if cargo nextest --version >/dev/null 2>&1; then
    echo "== build what the bus tests run: the slew binary and the nodes test binary"
    # (--workspace: the feature set of the whole build below, so it reuses these artifacts
    # and leaves the running binaries alone)
    NODES_BIN=$(cargo test --workspace --locked --no-run --test nodes --test bus_cli \
        --message-format=json-render-diagnostics | python3 tests/bus/cargo_executable.py nodes)
    export NODES_BIN
    mkdir -p target/nextest
    LOG="$(pwd)/target/nextest/workspace-tests.log"
    echo "== in the background: the rest of the test build, cargo nextest run, the doctests, the venv tests (output in $LOG)"
    # its own process group (job control on for this one job), so that a failing bus test
    # stops all of it
    set -m
    (
        set -e
        cargo nextest run --workspace --locked
        cargo test --workspace --locked --doc
        echo "== tests that need the venv (#[ignore]d in a plain cargo test)"
        cargo nextest run --workspace --locked --profile venv --run-ignored only -E 'binary(foreign)'
    ) > "$LOG" 2>&1 &
    workspace=$!
    set +m
    trap 'kill -- -"$workspace" 2>/dev/null || true' EXIT
    bus_tests streaming
    echo "== waiting for the workspace tests"
    rc=0
    wait "$workspace" || rc=$?
    trap - EXIT
    cat "$LOG"
    if [[ "$rc" -ne 0 ]]; then
        echo "FAIL: the workspace tests (exit $rc; output above, $LOG)" >&2
        exit "$rc"
    fi
    echo "== workspace tests passed"
    bus_tests quiet
else
    echo "== cargo test --workspace (no cargo-nextest here)"
    cargo test --workspace --locked
    echo "== tests that need the venv (#[ignore]d in a plain cargo test)"
    cargo test --locked --workspace --test foreign -- --ignored
    bus_tests all
fi

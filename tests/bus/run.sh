#!/usr/bin/env bash
# Bus tests of slew (issue 3): multi-process Rust tests over a real DDS bus and interop checks
# with independent implementations (Python Cyclone DDS, mcap + mcap-ros2-support, rosbags).
#
#   bash tests/bus/run.sh [--part streaming|quiet|all]     (default all)
#
# The sections come in two parts. `streaming` streams in real time beside whatever else runs:
# tests/run.sh builds and runs the CPU-bound workspace tests beside it. `quiet` holds slew tune
# (an identification: CPU-bound itself, 94 s alone, 351 s beside the workspace's build and
# tests) and the load test (its quiet baseline demo reads best on a machine doing nothing
# else) with the readers of its recording; tests/run.sh starts it after the workspace's tests.
# Every assertion of both parts holds on a saturated machine too (the load test's own loaded
# run; the whole of tests/run.sh has run beside two busy loops).
#
# 1. builds the binaries (`slew`, and the bus-only `slew-bus`) and the test, debug profile,
#    in the usual target dir (CARGO_TARGET_DIR is honoured);
# 2. creates .venv with `python3 -m venv` and installs tests/bus/requirements.txt (pinned);
# 3. re-executes itself in a private network namespace (`unshare --net`; as non-root also
#    `--user --map-root-user`), brings `lo` up with multicast on, and there runs:
#    - the Rust multi-process tests (crates/slew-bus/tests/nodes/multi_process.rs, `#[ignore]`d, run here with
#      --ignored), which start
#      `slew serve|play|plant|record` as separate processes;
#    - the flood of the solver service during a move (crates/slew-bus/tests/nodes/flood.rs, --ignored);
#    - live shaping (crates/slew-bus/tests/nodes/shape.rs, --ignored): a bursty, irregular target
#      stream through `slew shape`; the recorded setpoints are the offline filter bit for bit;
#    - `slew send` (crates/slew-bus/tests/nodes/send.rs, --ignored): answers equal the offline solve,
#      every kind played streams exactly its command's area samples, a bad kind is refused;
#    - slew tune (crates/slew-bus/tests/nodes/tune.rs, --ignored): the perturbed plant identified from
#      the recording, the redesigned command played, its residual at least 5x smaller;
#    - faults (crates/slew-bus/tests/nodes/faults.rs, --ignored): plant, playback, solver service and
#      recorder each killed with SIGKILL while the others run (and restarted), SIGTERM to every
#      node: grid kept, gaps marked, no jump on resume, at most a chunk interval lost;
#    - the demo's figures under load: `slew demo` once quiet and once while busy loops saturate
#      every core, plant and command figures identical (crates/slew-bus/tests/nodes/load.rs, --ignored);
#    - the replay round trip and the plant reproduction on the shipped recording
#      (crates/slew-bus/tests/nodes/replay_roundtrip.rs, likewise --ignored);
#    - a short `slew bench-bus` stream with a Python Cyclone DDS subscriber listening, and
#      short ones with every joint driven (--all-joints) and with live shaping (--shape);
#    - the Python MCAP readers on every recording; `slew info|analyze|plot` on the demo's (the
#      load test's quiet run);
#    - many hosts (issue 15): tests/net/links.py's emulated links checked (loss and delay as
#      asked), then tests/net/multihost.sh: the nodes on one host, on three hosts (network
#      namespaces inside this one), and on three hosts with 1 % loss and 5 ms delay per link and
#      the plant, the playback and the service each killed and restarted on its host, and on
#      three hosts with DDS Security (tests/net/make_enclaves.sh) and an unauthenticated peer
#      that must see nothing and move nothing; every setpoint delivered and answered, the
#      playback's timing at its one-host figure;
#    - plant reproduction: a demo of the perturbed, noisy scenario; its /gimbal/commands replayed
#      by `slew replay --keep-stamps` (each setpoint keeps the time of its tick, so the fresh
#      plant sees the same grid, skipped ticks included) into a fresh `slew plant` process, the /joint_states recorded by
#      `slew record` and compared with the demo's, bit for bit, by an independent reader
#      (compare_joint_states.py); and a control with another noise seed, which must differ.
# Nothing leaves the namespace; nothing outside it can disturb the tests.
set -euo pipefail

PART=all
case "${1:-}" in
    "") ;;
    --part)
        PART="${2:-}"
        [[ "$PART" == streaming || "$PART" == quiet || "$PART" == all ]] || {
            echo "tests/bus/run.sh: --part takes streaming, quiet or all, not '${PART}'" >&2
            exit 2
        }
        ;;
    *)
        echo "usage: bash tests/bus/run.sh [--part streaming|quiet|all]" >&2
        exit 2
        ;;
esac

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$ROOT"
TARGET="${CARGO_TARGET_DIR:-$ROOT/target}"

if [[ "${SLEW_IN_NETNS:-}" != 1 ]]; then
    # the bus crate's `nodes` test binary is run directly below: `cargo test` would hold the
    # target dir's lock for as long as a module runs (minutes), while tests/run.sh builds and
    # runs the workspace's tests beside these. tests/run.sh, which has built it, passes it in
    # NODES_BIN (and the `slew` binary beside it).
    if [[ -z "${NODES_BIN:-}" ]]; then
        echo "== bus tests: build"
        # --workspace, as tests/run.sh builds: the same feature set, so after `cargo test
        # --workspace` this builds nothing (with -p slew-bus, tokio and everything above it
        # would be compiled a second time with slew-bus's own features)
        NODES_BIN=$(cargo test --workspace --no-run --message-format=json-render-diagnostics \
            | python3 tests/bus/cargo_executable.py nodes)
    fi
    [[ -x "$NODES_BIN" ]] || { echo "no nodes test binary at '$NODES_BIN'" >&2; exit 1; }
    export NODES_BIN
    echo "== bus tests: python venv (.venv)"
    if [[ ! -x .venv/bin/python ]]; then
        python3 -m venv .venv
    fi
    .venv/bin/pip install -q --disable-pip-version-check -r tests/bus/requirements.txt
    echo "== bus tests: entering a private network namespace"
    if [[ "$(id -u)" == 0 ]]; then
        exec unshare --net env SLEW_IN_NETNS=1 bash "$0" "$@"
    else
        exec unshare --user --map-root-user --net env SLEW_IN_NETNS=1 bash "$0" "$@"
    fi
fi

# --- inside the namespace -------------------------------------------------------------------
ip link set lo up
ip link set lo multicast on
ip -brief addr show lo

# The `slew` binary with the bus subcommands, else the bus-only `slew-bus`.
SLEW_BIN="$TARGET/debug/slew"
if ! "$SLEW_BIN" demo --help >/dev/null 2>&1; then
    SLEW_BIN="$TARGET/debug/slew-bus"
fi
export SLEW_BIN
echo "using $SLEW_BIN"

OUT="$(mktemp -d /tmp/slew-bus-tests.XXXXXX)"
export SLEW_BUS_OUT="$OUT"
# Cyclone DDS (the Python peer) on loopback only.
export CYCLONEDDS_URI='<CycloneDDS><Domain><General><Interfaces><NetworkInterface name="lo" multicast="true"/></Interfaces></General></Domain></CycloneDDS>'

pids=()
cleanup() {
    for p in "${pids[@]:-}"; do
        [[ -n "$p" ]] && kill -INT "$p" 2>/dev/null || true
    done
    wait 2>/dev/null || true
}
trap cleanup EXIT INT TERM

# One module of the bus crate's `nodes` test binary, its ignored (DDS) tests one at a time. A
# filter that matches no test would pass silently, so the module's tests are counted first.
bus_module() {
    local module="$1" capture=(--nocapture)
    [[ "${2:-}" == --quiet-output ]] && capture=()
    local n
    n=$("$NODES_BIN" --ignored --list "$module::" 2>/dev/null | grep -c ': test$' || true)
    if [[ "$n" -eq 0 ]]; then
        echo "no ignored tests in module $module of the nodes test binary" >&2
        exit 1
    fi
    # as `cargo test` runs it: from the package's directory
    (cd "$ROOT/crates/slew-bus" && "$NODES_BIN" --ignored "${capture[@]}" --test-threads=1 "$module::")
}

part_streaming() {
    echo "== multi-process tests"
    bus_module multi_process --quiet-output

    echo "== flood: 8 clients x 25 requests on /slew/solve while a move streams (issue 14, load held)"
    bus_module flood

    echo "== slew shape: live shaping of a bursty target stream (issue 10)"
    bus_module shape
    echo "== slew send: solve, play and wait from the command line (issue 10)"
    bus_module send

    echo "== faults: each node killed (SIGKILL) and restarted while the others run; SIGTERM to all (issue 14)"
    bus_module faults

    echo "== replay round trip: a recording replayed onto the bus and recorded again, byte for byte"
    bus_module replay_roundtrip

    echo "== interop: Cyclone DDS subscriber during a short bench-bus stream"
    "$SLEW_BIN" bench-bus --duration 6 --out "$OUT/bench.mcap" &
    pids+=($!)
    bench_pid=$!
    .venv/bin/python tests/bus/cyclone_sub.py --seconds 12 --min 500 --joints 2
    wait "$bench_pid"

    echo "== bench-bus --all-joints and --shape (issue 10): every joint driven, and live shaping of a joystick stream"
    "$SLEW_BIN" bench-bus --duration 3 --all-joints --out "$OUT/bench-joints.mcap" | tee "$OUT/bench-joints.txt"
    grep -q "on every joint" "$OUT/bench-joints.txt"
    grep -q "lost between playback and recorder: 0 " "$OUT/bench-joints.txt"
    "$SLEW_BIN" bench-bus --duration 3 --shape --out "$OUT/bench-shape.mcap" | tee "$OUT/bench-shape.txt"
    grep -q "(live shaping)" "$OUT/bench-shape.txt"
    grep -q "sequence numbers missing 0," "$OUT/bench-shape.txt"

    echo "== interop: MCAP readers (multi-process test and bench recordings)"
    .venv/bin/python tests/bus/check_mcap.py "$OUT/play.mcap" "$OUT/bench.mcap" "$OUT/bench-joints.mcap" "$OUT/bench-shape.mcap"

    echo "== many hosts (issue 15): the emulated links, then the nodes on 1 and on 3 hosts, clean and with 1 % loss + 5 ms delay per link, a node killed and restarted on its host"
    python3 tests/net/links.py selftest
    NETOUT="$OUT/net"
    bash tests/net/multihost.sh --hosts 1 --out "$NETOUT" --name one-host
    bash tests/net/multihost.sh --hosts 3 --out "$NETOUT" --name three-hosts
    bash tests/net/multihost.sh --hosts 3 --loss 1 --delay-ms 5 --faults --out "$NETOUT" \
        --name three-hosts-lossy
    echo "== DDS Security on three hosts (issue 15): a test CA, every node authenticated; an unauthenticated peer sees nothing, moves nothing, calls nothing"
    bash tests/net/multihost.sh --hosts 3 --secure --moves 2 --out "$NETOUT" --name three-hosts-secure
    python3 tests/net/figures.py compare "$NETOUT/one-host.json" "$NETOUT/three-hosts.json" \
        "$NETOUT/three-hosts-lossy.json" "$NETOUT/three-hosts-secure.json"

    echo "== plant reproduction: a demo of the perturbed, noisy scenario, its /gimbal/commands replayed into a fresh slew plant"
    PERT=config/mace-perturbed.toml
    "$SLEW_BIN" demo --config "$PERT" --out "$OUT/demo-perturbed.mcap"
    reproduce() { # reproduce OUT.mcap RATE [plant options]: replay the setpoints into a fresh plant
        local out="$1" rate="$2"
        shift 2
        "$SLEW_BIN" record --config "$PERT" --out "$out" &
        local rec=$!
        "$SLEW_BIN" plant --config "$PERT" "$@" &
        local plant=$!
        pids+=("$rec" "$plant")
        "$SLEW_BIN" replay "$OUT/demo-perturbed.mcap" --config "$PERT" --topics /gimbal/commands \
            --rate "$rate" --wait 30 --wait-matching-subscriptions 2 --keep-stamps
        sleep 1
        kill -INT "$plant" "$rec"
        wait "$plant" "$rec"
    }
    # at the recorded rate: keep-last 8 leaves a lagging plant the 16 ms it has on the live bus
    reproduce "$OUT/reproduced.mcap" 1
    .venv/bin/python tests/bus/compare_joint_states.py "$OUT/demo-perturbed.mcap" "$OUT/reproduced.mcap"
    echo "-- control: with another noise seed the joint states must differ"
    reproduce "$OUT/reproduced-seed8.mcap" 4 --seed 8
    # (the comparison's own verdict goes to a log: here its "FAIL" is the expected outcome)
    if .venv/bin/python tests/bus/compare_joint_states.py "$OUT/demo-perturbed.mcap" "$OUT/reproduced-seed8.mcap" > "$OUT/control.log"; then
        echo "FAIL: a plant with another seed reproduced the recording: the comparison cannot fail"
        exit 1
    fi
    echo "ok: the control differs as it must ($(head -1 "$OUT/control.log" | sed 's/^FAIL: //'))"
}

part_quiet() {
    echo "== slew tune on the perturbed plant: identify from the recording, redesign, play again (issue 11)"
    bus_module tune

    echo "== the demo's figures on a quiet and on a saturated machine (issue 14, time that belongs to the data)"
    bus_module load

    echo "== the demo's recording (the load test's quiet \`slew demo\`): MCAP readers, info, analyze, plot"
    DEMO="$OUT/demo-quiet.mcap"
    .venv/bin/python tests/bus/check_mcap.py "$DEMO"
    "$SLEW_BIN" info "$DEMO"
    "$SLEW_BIN" analyze "$DEMO" --json > "$OUT/demo-analyze.json"
    .venv/bin/python tests/bus/check_analyze.py "$OUT/demo-analyze.json" \
        "$(grep -c '^\[\[demo.commands\]\]' config/mace.toml)"
    "$SLEW_BIN" plot "$DEMO" --out "$OUT/demo-plot.svg"
    test -s "$OUT/demo-plot.svg"
}

case "$PART" in
    streaming) part_streaming ;;
    quiet) part_quiet ;;
    all)
        part_streaming
        part_quiet
        ;;
esac

echo "== bus tests ($PART) passed (recordings in $OUT)"

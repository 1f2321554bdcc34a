#!/usr/bin/env bash
# The slew nodes on simulated hosts joined by emulated links (issue 15):
#
#   bash tests/net/multihost.sh --hosts 1|3 [--loss PCT] [--delay-ms MS] [--moves N]
#                               [--faults] [--secure] [--out DIR] [--name NAME]
#
# With --hosts 3: the solver service and the client (`slew send`) on host 1 (the workstation),
# the playback on host 2 (next to the servo's drive), the plant and the recorder on host 3 (the
# logging box), each node a separate process given its host's address in `dds.interfaces`; the
# hosts are network namespaces joined by tests/net/links.py (LOSS % of the frames on every link
# dropped, each delayed MS ms). With --hosts 1 every node runs on the one host: the baseline.
# N moves (time-optimal and shaped commands of config/mace.toml's design problem) are sent
# with `slew send --play --wait`, everything is recorded on host 3 and analysed with
# `slew analyze`; tests/net/figures.py prints the figures and checks them (every setpoint
# delivered to the plant and answered, none lost, every move done). With --faults, afterwards:
# the plant on its host is killed (SIGKILL) during a move and restarted while the others run,
# then the playback and the solver service likewise between moves; the next move (solved by the
# new service, played by the new playback) must be whole. With --secure, DDS Security: each
# host's nodes authenticate with that host's enclave (tests/net/make_enclaves.sh: a test CA,
# `[dds.security]`), and two outsiders on host 1, an unauthenticated peer and a "stranger"
# authenticated by the same CA but permitted none of slew's topics, each record all along,
# replay the setpoints of recordings/mace-demo.mcap onto /gimbal/commands before the moves and
# call /slew/solve: each must record nothing but its own setpoints, the plant must take none of
# them, and their calls must go unanswered.
#
# Writes DIR/NAME.json (figures) and DIR/NAME/* (configs, logs, recording). Runs as root in a
# private network namespace: re-executes itself in one (`unshare --net`) unless SLEW_IN_NETNS=1
# (tests/bus/run.sh's namespace). SLEW_BIN names the binary (default target/debug/slew).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
NET="$ROOT/tests/net"
if [[ "${SLEW_IN_NETNS:-}" != 1 ]]; then
    if [[ "$(id -u)" == 0 ]]; then
        exec unshare --net env SLEW_IN_NETNS=1 bash "$0" "$@"
    else
        exec unshare --user --map-root-user --net env SLEW_IN_NETNS=1 bash "$0" "$@"
    fi
fi

HOSTS=3 LOSS=0 DELAY=0 MOVES=3 FAULTS=0 SECURE=0 OUT="" NAME=""
while [[ $# -gt 0 ]]; do
    case "$1" in
        --hosts) HOSTS="$2"; shift 2 ;;
        --loss) LOSS="$2"; shift 2 ;;
        --delay-ms) DELAY="$2"; shift 2 ;;
        --moves) MOVES="$2"; shift 2 ;;
        --faults) FAULTS=1; shift ;;
        --secure) SECURE=1; shift ;;
        --out) OUT="$2"; shift 2 ;;
        --name) NAME="$2"; shift 2 ;;
        *) echo "multihost.sh: unknown option $1 (see the header of $0)" >&2; exit 2 ;;
    esac
done
if [[ "$HOSTS" != 1 && "$HOSTS" != 3 ]]; then
    echo "multihost.sh: --hosts must be 1 or 3, not $HOSTS" >&2
    exit 2
fi
NAME="${NAME:-hosts$HOSTS-loss$LOSS-delay$DELAY}"
OUT="${OUT:-$(mktemp -d /tmp/slew-multihost.XXXXXX)}"
RUN="$OUT/$NAME"
rm -rf "$RUN"
mkdir -p "$RUN"
SLEW_BIN="${SLEW_BIN:-$ROOT/target/debug/slew}"
PY="${PYTHON:-python3}"
ip link set lo up

pids=()
hub=""
cleanup() {
    for p in "${pids[@]:-}"; do
        [[ -n "$p" ]] && kill -INT "$p" 2>/dev/null || true
    done
    for p in "${pids[@]:-}"; do
        [[ -n "$p" ]] && wait "$p" 2>/dev/null || true
    done
    if [[ -n "$hub" ]]; then
        kill -TERM "$hub" 2>/dev/null || true
        wait "$hub" 2>/dev/null || true
    fi
}
trap cleanup EXIT INT TERM

"$PY" "$NET/links.py" hub --hosts "$HOSTS" --loss "$LOSS" --delay-ms "$DELAY" --dir "$RUN/links" &
hub=$!
for _ in $(seq 200); do
    [[ -f "$RUN/links/ready" ]] && break
    sleep 0.05
done
[[ -f "$RUN/links/ready" ]] || { echo "multihost.sh: the hosts did not come up" >&2; exit 1; }

# role -> host: service and client on A, playback on B, plant and recorder on C
if [[ "$HOSTS" == 3 ]]; then A=1 B=2 C=3; else A=1 B=1 C=1; fi
# each host's config: config/mace.toml with DDS on that host's address only
for h in $(seq "$HOSTS"); do
    sed "s/^interfaces = \[\"127.0.0.1\"\].*/interfaces = [\"10.77.0.$h\"]/" \
        "$ROOT/config/mace.toml" > "$RUN/host$h.toml"
    grep -q "^interfaces = \[\"10.77.0.$h\"\]" "$RUN/host$h.toml"
done
# the outsiders (with --secure), both on host 1: "intruder", host 1's config without
# [dds.security] (unauthenticated), and "stranger", authenticated by the CA but permitted none of
# slew's topics (its own lax governance lets its stack create the endpoints: the others' checks
# must keep it out)
cp "$RUN/host1.toml" "$RUN/intruder.toml"
if [[ "$SECURE" == 1 ]]; then
    bash "$NET/make_enclaves.sh" "$RUN/keys" workstation drive logger --stranger stranger
    names=(workstation drive logger)
    for h in $(seq "$HOSTS"); do
        # with one host every node is the workstation; with three, each host its own identity
        role=$h
        [[ "$HOSTS" == 1 ]] && role=1
        printf '\n[dds.security]\nenclave = "keys/%s"\n' "${names[$((role - 1))]}" >> "$RUN/host$h.toml"
    done
    cp "$RUN/intruder.toml" "$RUN/stranger.toml"
    printf '\n[dds.security]\nenclave = "keys/stranger"\n' >> "$RUN/stranger.toml"
fi
on() { # on HOST CMD...: run CMD in that host's network namespace (nsenter execs CMD)
    local h="$1"
    shift
    nsenter -t "$(cat "$RUN/links/host$h.pid")" -n "$@"
}
export RUST_LOG="info,rustdds=off,ros2_client=error"
node() { # node HOST NAME SUBCOMMAND [ARGS]: start a node, its log in RUN/NAME.log
    local h="$1" name="$2" sub="$3"
    shift 3
    # nsenter itself in the background (not the function `on`, a subshell): $! is the node
    nsenter -t "$(cat "$RUN/links/host$h.pid")" -n \
        "$SLEW_BIN" "$sub" --config "$RUN/host$h.toml" "$@" > "$RUN/$name.log" 2>&1 &
    pids+=($!)
    eval "pid_$name=$!"
}

# the moves: config/mace.toml's design problem (radians) with its zeros ignored (no 10 s tail),
# played time-optimal and shaped (the zvd-conv reply, 81 impulses, is larger than a datagram)
sed -n '/^\[design.system\]/,/^\[demo\]/p' "$ROOT/config/mace.toml" | grep -v '^\[demo\]' \
    | sed 's/^\[design\./[/' > "$RUN/problem.toml"
printf '\n[design]\nzeros = "ignore"\n' >> "$RUN/problem.toml"
KINDS=(time-optimal zvd-conv ei smooth)

t0=$(date +%s.%N)
OUTSIDERS=()
if [[ "$SECURE" == 1 ]]; then
    OUTSIDERS=(intruder stranger)
fi
for o in "${OUTSIDERS[@]}"; do # each records every slew topic all along
    nsenter -t "$(cat "$RUN/links/host1.pid")" -n "$SLEW_BIN" record --config "$RUN/$o.toml" \
        --out "$RUN/$o.mcap" > "$RUN/$o-record.log" 2>&1 &
    pids+=($!)
done
node "$C" record record --out "$RUN/rec.mcap"
node "$C" plant plant
node "$A" serve serve
node "$B" play play
# discovery: the playback streams once the plant and the recorder on host C are matched
for _ in $(seq 600); do
    grep -q "subscribers: streaming" "$RUN/play.log" 2>/dev/null && break
    if grep -q "streaming anyway" "$RUN/play.log" 2>/dev/null; then
        echo "multihost.sh: the playback did not discover the plant and the recorder" >&2
        cat "$RUN/play.log" >&2
        exit 1
    fi
    sleep 0.05
done
t1=$(date +%s.%N)
discovery=$(awk "BEGIN { printf \"%.2f\", $t1 - $t0 }")
echo "playback matched the plant and the recorder $discovery s after the nodes started"

if [[ "$SECURE" == 1 ]]; then
    outsider_sent=$("$SLEW_BIN" info "$ROOT/recordings/mace-demo.mcap" \
        | sed -n 's|.*Topic: /gimbal/commands .*Count: \([0-9]*\).*|\1|p')
fi
for o in "${OUTSIDERS[@]}"; do
    echo "-- the $o on host 1 replays $outsider_sent setpoints onto /gimbal/commands"
    # the outsider's own recorder must match its replay first (a participant joining a secure
    # domain is turned away by every secure peer in turn), so the replay starts once its one
    # reader has matched and held, within 60 s (--wait-matching-subscriptions). At 4x the
    # recorded rate the recording's keep-last 8 is 4 ms of repair history: on a loaded machine
    # (fresh clone of 57d7406, benches beside) the stranger's recorder lost 1319 of 8637 that
    # a reliable writer could no longer resend; --qos-depth 5000 is the live config's 2.5 s
    on 1 "$SLEW_BIN" replay "$ROOT/recordings/mace-demo.mcap" --config "$RUN/$o.toml" \
        --topics /gimbal/commands --rate 4 --wait 60 --wait-matching-subscriptions 1 \
        --qos-depth 5000 \
        > "$RUN/$o-replay.log" 2>&1 \
        || { echo "multihost.sh: the $o's replay failed" >&2; cat "$RUN/$o-replay.log" >&2; exit 1; }
    echo "-- the $o calls /slew/solve"
    if on 1 "$SLEW_BIN" send "$RUN/problem.toml" --config "$RUN/$o.toml" --timeout 5 \
        > "$RUN/$o-send.log" 2>&1; then
        echo "multihost.sh: FAIL: the $o's /slew/solve call was answered" >&2
        exit 1
    fi
    echo "ok: its call went unanswered ($(grep -m1 "slew send:" "$RUN/$o-send.log"))"
done

send() { # send KIND [ARGS]: solve on host A's service, play, wait until done
    local kind="$1"
    shift
    on "$A" "$SLEW_BIN" send "$RUN/problem.toml" --config "$RUN/host$A.toml" --kind "$kind" \
        --play --wait --hold 1.5 --timeout 60 --wait-matching-subscriptions 2 "$@" \
        >> "$RUN/send.log" 2>&1
}
for i in $(seq 0 $((MOVES - 1))); do
    kind="${KINDS[$((i % ${#KINDS[@]}))]}"
    s=$(date +%s.%N)
    send "$kind" || { echo "multihost.sh: move $i ($kind) failed" >&2; cat "$RUN/send.log" >&2; exit 1; }
    echo "move $i ($kind) done, $(awk "BEGIN { printf \"%.1f\", $(date +%s.%N) - $s }") s with the client's discovery"
done

if [[ "$FAULTS" == 1 ]]; then
    echo "-- faults: the plant on host $C killed (SIGKILL) during a move and restarted"
    on "$A" "$SLEW_BIN" send "$RUN/problem.toml" --config "$RUN/host$A.toml" \
        --play --wait --hold 4 --timeout 60 --wait-matching-subscriptions 2 >> "$RUN/send.log" 2>&1 &
    sender=$!
    # kill once the move streams (its first progress line), whatever the client's discovery took
    before=$(grep -c "playing" "$RUN/send.log" || true)
    for _ in $(seq 600); do
        [[ "$(grep -c "playing" "$RUN/send.log" || true)" -gt "$before" ]] && break
        sleep 0.05
    done
    kill -KILL "$pid_plant"
    wait "$pid_plant" 2>/dev/null || true
    sleep 0.5
    node "$C" plant_restarted plant
    wait "$sender" || { echo "multihost.sh: the move during the plant's restart failed" >&2; exit 1; }
    echo "-- faults: the playback on host $B killed (SIGKILL) between moves and restarted"
    # between moves, not at the end of one: a setpoint lost on the links is repaired by its
    # writer on its next heartbeat (RustDDS: every 100 ms while a reader is behind), and a writer
    # killed first takes its unrepaired last setpoints with it (a run killed at the done status
    # lost 2 of the recorder's)
    sleep 1.5
    kill -KILL "$pid_play"
    wait "$pid_play" 2>/dev/null || true
    node "$B" play_restarted play
    echo "-- faults: the solver service on host $A killed (SIGKILL) and restarted"
    kill -KILL "$pid_serve"
    wait "$pid_serve" 2>/dev/null || true
    node "$A" serve_restarted serve
    send time-optimal || { echo "multihost.sh: the move after the restarts failed" >&2; exit 1; }
fi

sleep 1
# CPU seconds (user + system) of each node still running, from /proc before it is stopped
tick=$(getconf CLK_TCK)
for n in record plant serve play plant_restarted play_restarted serve_restarted; do
    p="$(eval echo "\${pid_$n:-}")"
    [[ -n "$p" && -r "/proc/$p/stat" ]] || continue
    awk -v n="$n" -v t="$tick" '{ printf "%s %.3f\n", n, ($14 + $15) / t }' "/proc/$p/stat"
done > "$RUN/cpu.txt"
# the playback first: on SIGINT it exits once every reader has acknowledged its last setpoints,
# so the plant and the recorder then hold all it sent while they were matched. All stopped at
# once, each lost the last few in its own number (the plant took 5288 of 5290, the recorder
# recorded 5287), and the count check below saw one setpoint "from elsewhere".
for p in "${pid_play:-}" "${pid_play_restarted:-}"; do
    [[ -n "$p" ]] && kill -INT "$p" 2>/dev/null || true
done
for p in "${pid_play:-}" "${pid_play_restarted:-}"; do
    [[ -n "$p" ]] && wait "$p" 2>/dev/null || true
done
sleep 0.3
cleanup
pids=()
hub=""
"$SLEW_BIN" analyze "$RUN/rec.mcap" --json > "$RUN/analyze.json"
# the playback's own timing (its exit summary; a killed playback has none, its successor does)
grep -h "loop wake lateness" "$RUN"/play*.log > "$RUN/playback-timing.txt" || true
# what the plant took (its exit summary) and, with --secure, what the unauthenticated peer recorded
grep -h "^plant: .* setpoints" "$RUN"/plant*.log > "$RUN/plant-summary.txt" || true
# what the playback sent (its exit summary; a killed one writes none)
grep -h "^play: [0-9]* commands" "$RUN"/play*.log > "$RUN/playback-summary.txt" || true
extra=()
for o in "${OUTSIDERS[@]}"; do
    extra+=(--outsider-record "$RUN/$o-record.log" --outsider-sent "$outsider_sent")
done
"$PY" "$NET/figures.py" check "$RUN/analyze.json" --links "$RUN/links/stats.json" \
    --playback-timing "$RUN/playback-timing.txt" --plant-summary "$RUN/plant-summary.txt" \
    --playback-summary "$RUN/playback-summary.txt" \
    --cpu "$RUN/cpu.txt" --secure "$SECURE" "${extra[@]}" \
    --moves "$MOVES" --faults "$FAULTS" --hosts "$HOSTS" --loss "$LOSS" --delay-ms "$DELAY" \
    --discovery-s "$discovery" --out "$OUT/$NAME.json"

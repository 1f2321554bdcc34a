#!/usr/bin/env bash
# Bring up the whole slew system as separate processes (what `ros2 launch` would do):
#   launch-scripts/system.sh [CONFIG] [RECORDING.mcap]
# Starts record, serve, plant and play; Ctrl-C (or SIGTERM) stops them all cleanly (SIGINT to
# each, the recorder finishes its file). Send commands with any ROS 2 client, e.g.
#   ros2 service call /slew/solve slew_interfaces/srv/SolveCommand "{problem_toml: '...'}"
#   ros2 topic pub --once /slew/play slew_interfaces/msg/Play "{command_id: '<id>'}"
set -euo pipefail
DIR="$(dirname "${BASH_SOURCE[0]}")"
source "$DIR/common.sh"
OUT="${2:-$ROOT/recordings/system-$(date -u +%Y%m%d-%H%M%S).mcap}"

pids=()
stop() {
    trap - INT TERM
    echo "stopping ${#pids[@]} nodes"
    for p in "${pids[@]}"; do kill -INT "$p" 2>/dev/null || true; done
    for p in "${pids[@]}"; do wait "$p" 2>/dev/null || true; done
    exit 0
}
trap stop INT TERM

"$DIR/record.sh" "$CONFIG" --out "$OUT" & pids+=($!)
"$DIR/serve.sh" "$CONFIG" & pids+=($!)
"$DIR/plant.sh" "$CONFIG" & pids+=($!)
"$DIR/play.sh" "$CONFIG" & pids+=($!)
echo "slew system up (pids ${pids[*]}), recording to $OUT; Ctrl-C to stop"
wait -n "${pids[@]}" || true
echo "a node exited"
stop

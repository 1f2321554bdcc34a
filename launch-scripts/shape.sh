#!/usr/bin/env bash
# Start the slew shape node as its own process: launch-scripts/shape.sh [CONFIG] [extra args...]
# (live shaping: targets on /gimbal/targets -> shaped setpoints on /gimbal/commands; run it instead of play.sh)
# Stops cleanly (and, for record, finishes the MCAP file) on Ctrl-C / SIGTERM.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
shift || true
exec "${SLEW_CMD[@]}" shape --config "$CONFIG" "$@"

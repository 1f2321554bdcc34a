#!/usr/bin/env bash
# Start the slew play node as its own process: launch-scripts/play.sh [CONFIG] [extra args...]
# Stops cleanly (and, for record, finishes the MCAP file) on Ctrl-C / SIGTERM.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
shift || true
exec "${SLEW_CMD[@]}" play --config "$CONFIG" "$@"

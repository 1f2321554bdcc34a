#!/usr/bin/env bash
# Start the slew record node as its own process: launch-scripts/record.sh [CONFIG] [extra args...]
# Stops cleanly (and, for record, finishes the MCAP file) on Ctrl-C / SIGTERM.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
shift || true
exec "${SLEW_CMD[@]}" record --config "$CONFIG" "$@"

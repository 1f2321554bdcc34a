# Sourced by the launch scripts: finds the `slew` binary (SLEW overrides), else runs it through
# cargo (release profile).
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
TARGET="${CARGO_TARGET_DIR:-$ROOT/target}"
if [[ -n "${SLEW:-}" ]]; then
    SLEW_CMD=("$SLEW")
elif [[ -x "$TARGET/release/slew" ]]; then
    SLEW_CMD=("$TARGET/release/slew")
elif [[ -x "$TARGET/debug/slew" ]]; then
    SLEW_CMD=("$TARGET/debug/slew")
else
    SLEW_CMD=(cargo run --quiet --release --manifest-path "$ROOT/Cargo.toml" --bin slew --)
fi
CONFIG="${1:-$ROOT/config/mace.toml}"

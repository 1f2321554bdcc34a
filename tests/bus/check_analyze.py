"""Checks `slew analyze --json` of a fresh `slew demo` recording (issue 5).

    check_analyze.py ANALYZE.json EXPECTED_MOVES

Every play of the demo is found (from /slew/status), each is `done` with no setpoint lost (a
move no Play sent, the live-shaped segment, found on the setpoints, has setpoints), the intact
file has no decode errors, and the first move (time-optimal, no zeros, so no tail) ends
its command within one 2 ms sample of the solver's arrival time and leaves a residual under
0.1 % of the move on the matching plant (config/mace.toml: truth = design model).
"""

import json
import sys


def main():
    if len(sys.argv) != 3:
        print(__doc__)
        return 2
    with open(sys.argv[1]) as f:
        a = json.load(f)
    expected = int(sys.argv[2])
    moves = a["moves"]
    problems = []
    if len(moves) != expected:
        problems.append(f"{len(moves)} moves found, expected {expected}")
    if not a["integrity"]["finished"]:
        problems.append("the recording is not finished")
    if a["decode_errors"]:
        problems.append(f"decode errors: {a['decode_errors']}")
    for m in moves:
        name = f"move {m['index']} ({m['kind']})"
        if m["source"] == "setpoints":
            # a stream no Play sent (the demo's live-shaped segment): no status to be done,
            # no count of ticks sent to lose any against; it must be there
            if not m["setpoints_recorded"]:
                problems.append(f"{name}: no setpoints")
            continue
        if m["state"] != "done":
            problems.append(f"{name}: state {m['state']}")
        if m["setpoints_lost"] != 0:
            problems.append(f"{name}: {m['setpoints_lost']} setpoints lost")
    # the first demo command: time-optimal without zeros (no tail), so the setpoints stop
    # changing at the solver's arrival time
    first = moves[0] if moves else None
    # (the service answers with the canonical kind name; recordings before it say time_optimal)
    if first is None or first["kind"] not in ("time-optimal", "time_optimal"):
        problems.append("the first move is not the time-optimal command")
    else:
        if abs(first["command_end_s"] - first["arrival_time_s"]) > 0.002:
            problems.append(
                f"first move: command ends at {first['command_end_s']:.4f} s, solver t_n "
                f"{first['arrival_time_s']:.4f} s"
            )
        if first["peak_residual_pct"] >= 0.1:
            problems.append(f"first move residual {first['peak_residual_pct']} % of the move")
    if problems:
        print("FAIL: " + "; ".join(problems))
        return 1
    print(
        f"analyze: {len(moves)} moves, every play done, none lost; first residual "
        f"{first['peak_residual_pct']:.4f} % of the move"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())

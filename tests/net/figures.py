#!/usr/bin/env python3
"""Figures and checks of a multi-host run (tests/net/multihost.sh), from `slew analyze --json`.

    figures.py check ANALYZE.json --links STATS.json --moves N --faults 0|1 --hosts H
                     --loss PCT --delay-ms MS --discovery-s S --out RUN.json
        prints the run's figures, checks them and writes them to RUN.json:
        every move done and its Play recorded; every move's setpoints recorded as the playback sent them
        (none lost), answered by the plant (no state missing) and in sequence; the plant took
        no setpoint the playback did not send (its exit summary); without --faults, the
        playback's whole stream (moves and idle setpoints: its exit summary) recorded and taken
        by the plant, to the last; with --secure, each
        outsider's recorder recorded nothing but its own replay; with loss, the
        links did drop frames (the loss was there and reliable QoS repaired it); with --faults,
        the move during the plant's restart shows the plant's gap and no setpoint lost, and the
        move after the playback's restart is whole.

    figures.py compare BASE.json RUN.json...
        a table of the runs; checks that the playback's timing on every run stays at the
        baseline's (its loop's wake lateness p99 within max(2 x base, base + 0.5 ms)): the
        links delay the stream, they must not disturb the 500 Hz loop that produces it.
"""

import argparse
import json
import re
import sys


def topic(d, name):
    return next((t for t in d["topics"] if t["topic"] == name), None)


def playback_timing(path):
    """The playback's loop timing from its exit summary: wake lateness and wake period error
    p50/p99/max (us), of the last playback that exited (a killed one writes none)."""
    lines = [ln for ln in open(path) if "loop wake lateness" in ln]
    if not lines:
        return None
    m = re.search(r"wake lateness p50/p99/max ([\d.]+)/([\d.]+)/([\d.]+) us, wake period "
                  r"error ([\d.]+)/([\d.]+)/([\d.]+) us", lines[-1])
    if not m:
        return None
    v = [float(x) for x in m.groups()]
    return {"wake_lateness_us": {"p50": v[0], "p99": v[1], "max": v[2]},
            "wake_period_error_us": {"p50": v[3], "p99": v[4], "max": v[5]}}


def check(a):
    d = json.load(open(a.analyze))
    links = json.load(open(a.links))
    moves = [m for m in d["moves"] if m["source"] == "status"]
    bad = []
    want = a.moves + (2 if a.faults else 0)
    if len(moves) != want:
        bad.append(f"{len(moves)} moves in the recording, {want} played")
    for i, m in enumerate(moves):
        fault_move = a.faults and i == a.moves  # the plant was killed during this one
        if m["state"] != "done":
            bad.append(f"move {i} {m['command_id']}: state {m['state']}")
        if m["setpoints_lost"] != 0:
            bad.append(f"move {i}: {m['setpoints_lost']} setpoints the playback sent are not "
                       "in the recording")
        if m["sequence_missing"] or m["sequence_out_of_order"]:
            bad.append(f"move {i}: sequence missing {m['sequence_missing']}, out of order "
                       f"{m['sequence_out_of_order']}")
        if fault_move:
            if m["states_missing"] == 0:
                bad.append(f"move {i}: the plant was killed during it, yet no joint state is "
                           "missing: the gap is not marked")
        elif m["states_missing"] != 0:
            bad.append(f"move {i}: the plant did not answer {m['states_missing']} setpoints")
    plays = topic(d, "/slew/play")
    if (plays["messages"] if plays else 0) != len(moves):
        bad.append(f"{plays['messages'] if plays else 0} Plays in the recording, {len(moves)} "
                   "moves played")
    sp = d["setpoints"]
    js = topic(d, "/joint_states")
    sent = sum(h["frames_sent"] for h in links["hosts"])
    dropped = sum(h["frames_dropped"] for h in links["hosts"])
    plant_took = sum(int(m.group(1)) for m in
                     (re.match(r"plant: (\d+) setpoints", ln) for ln in open(a.plant_summary))
                     if m)
    cpu = {ln.split()[0]: float(ln.split()[1]) for ln in open(a.cpu) if ln.strip()}
    cmd = topic(d, "/gimbal/commands")
    recorded = cmd["messages"] if cmd else 0
    # the plant takes the setpoints the recorder records (a restarted plant misses its gap):
    # more would be setpoints from someone else
    if plant_took > recorded:
        bad.append(f"the plant took {plant_took} setpoints, the playback sent {recorded}: "
                   f"{plant_took - recorded} came from elsewhere")
    # without faults every node ends cleanly, the playback first (it exits once its readers
    # have acknowledged its last setpoint): the recorder and the plant hold every setpoint of
    # the stream, idle ones included, to the last
    streamed = sum(int(m.group(1)) + int(m.group(2)) for m in
               (re.match(r"play: \d+ commands, (\d+) ticks sent, .* idle stream: (\d+) sent", ln)
                for ln in open(a.playback_summary))
               if m)
    if not a.faults and not (plant_took == recorded == streamed):
        bad.append(f"the playback sent {streamed} setpoints (its exit summary), the recorder "
                   f"recorded {recorded}, the plant took {plant_took}: all three must agree")
    outsiders = {}
    if a.secure and not a.outsider_record:
        bad.append("--secure without the outsiders' recorder logs")
    for log in a.outsider_record:
        # its recorder's summary: `  TOPIC: N` per topic; it may hold only its own replay
        text = open(log).read()
        got = {t: int(n) for t, n in re.findall(r"^\s+(/\S+): (\d+)$", text, re.M)}
        outsiders[log] = got
        seen = {t: n for t, n in got.items() if n and t != "/gimbal/commands"}
        if not got or seen or got.get("/gimbal/commands") != a.outsider_sent:
            bad.append(f"{log}: the outsider recorded {got} (expected nothing but its own "
                       f"{a.outsider_sent} setpoints)")
    playback = playback_timing(a.playback_timing)
    if playback is None:
        bad.append("no timing summary from the playback")
    if a.loss > 0 and a.hosts > 1 and dropped == 0:
        bad.append("the links dropped no frame: the loss was not there")
    fig = {
        "hosts": a.hosts,
        "loss_pct": a.loss,
        "delay_ms": a.delay_ms,
        "faults": bool(a.faults),
        "secure": bool(a.secure),
        "plant_setpoints": plant_took,
        "outsiders_recorded": outsiders,
        "cpu_s": cpu,
        # cores the nodes kept busy on average over the recording
        "cpu_cores": round(sum(cpu.values()) / d["duration_s"], 3) if d["duration_s"] else None,
        "discovery_s": a.discovery_s,
        "moves": len(moves),
        "moves_done": sum(m["state"] == "done" for m in moves),
        "setpoints": recorded,
        "setpoints_lost": sum(m["setpoints_lost"] or 0 for m in moves),
        "states_missing": sum(m["states_missing"] for m in moves),
        "playback": playback,
        "arrival_period_error_us": sp["arrival_period_error_us"],
        "setpoint_latency_us": cmd["latency_us"] if cmd else None,
        "joint_state_latency_us": js["latency_us"] if js else None,
        "end_to_end_latency_us_p99": max(
            (m["end_to_end_latency_us"]["p99"] or 0 for m in moves), default=None),
        "residual_pct": [round(m["peak_residual_pct"], 4) for m in moves],
        "link_frames": sent,
        "link_frames_dropped": dropped,
    }
    json.dump(fig, open(a.out, "w"), indent=1)
    print(row_header())
    print(row(fig))
    if bad:
        print("FAIL:\n  " + "\n  ".join(bad))
        sys.exit(1)
    print(f"ok: {fig['moves_done']} moves done, {fig['setpoints']} setpoints, none lost, every "
          f"one answered by the plant{' (but the killed plant gap)' if a.faults else ''}; the "
          f"plant took {plant_took} setpoints, none from elsewhere"
          + (f"; the {len(outsiders)} outsiders recorded nothing but their own setpoints"
             if a.secure else ""))


def q(x, k):
    v = x.get(k) if x else None
    return "-" if v is None else f"{v:.0f}"


def row_header():
    return ("| hosts | loss % | delay ms | faults | secure | discovery s | moves | setpoints | lost | "
            "unanswered | playback wake late p50/p99 us | period err p99 us | arrival p99 us | "
            "latency p50/p99 us | CPU cores (all nodes) | frames dropped |\n|" + "---|" * 16)


def row(f):
    pb = f["playback"] or {}
    return (f"| {f['hosts']} | {f['loss_pct']:g} | {f['delay_ms']:g} | "
            f"{'yes' if f['faults'] else 'no'} | {'yes' if f['secure'] else 'no'} | "
            f"{f['discovery_s']:.2f} | {f['moves_done']}/"
            f"{f['moves']} | {f['setpoints']} | {f['setpoints_lost']} | {f['states_missing']} | "
            f"{q(pb.get('wake_lateness_us'), 'p50')}/{q(pb.get('wake_lateness_us'), 'p99')} | "
            f"{q(pb.get('wake_period_error_us'), 'p99')} | "
            f"{q(f['arrival_period_error_us'], 'p99')} | "
            f"{q(f['setpoint_latency_us'], 'p50')}/{q(f['setpoint_latency_us'], 'p99')} | "
            f"{f['cpu_cores']:.2f} | {f['link_frames_dropped']}/{f['link_frames']} |")


def compare(a):
    base = json.load(open(a.base))
    runs = [json.load(open(p)) for p in a.runs]
    print(row_header())
    for f in [base] + runs:
        print(row(f))
    def p99(f):
        return f["playback"]["wake_lateness_us"]["p99"]

    b99 = p99(base)
    bound = max(2 * b99, b99 + 500)
    bad = [f"{f['hosts']} hosts, loss {f['loss_pct']} %, delay {f['delay_ms']} ms: playback "
           f"wake lateness p99 {p99(f):.0f} us, the one-host run's {b99:.0f} us (bound "
           f"{bound:.0f} us)"
           for f in runs if p99(f) > bound]
    if bad:
        print("FAIL:\n  " + "\n  ".join(bad))
        sys.exit(1)
    print(f"ok: the playback's wake lateness p99 stays within {bound:.0f} us on every run "
          f"(one host: {b99:.0f} us)")


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("check")
    c.add_argument("analyze")
    c.add_argument("--links", required=True)
    c.add_argument("--playback-timing", required=True,
                   help="the playback's exit summary lines (`loop wake lateness ...`)")
    c.add_argument("--plant-summary", required=True,
                   help="the plant's exit summary lines (`plant: N setpoints ...`)")
    c.add_argument("--playback-summary", required=True,
                   help="the playback's exit summary lines (`play: N commands, ...`)")
    c.add_argument("--cpu", required=True, help="lines `NODE SECONDS` (user + system CPU)")
    c.add_argument("--secure", type=int, default=0)
    c.add_argument("--outsider-record", action="append", default=[],
                   help="with --secure: an outsider's recorder log (repeat for each)")
    c.add_argument("--outsider-sent", type=int, default=0,
                   help="with --secure: the setpoints each outsider replayed")
    c.add_argument("--moves", type=int, required=True)
    c.add_argument("--faults", type=int, default=0)
    c.add_argument("--hosts", type=int, required=True)
    c.add_argument("--loss", type=float, default=0.0)
    c.add_argument("--delay-ms", type=float, default=0.0)
    c.add_argument("--discovery-s", type=float, required=True)
    c.add_argument("--out", required=True)
    m = sub.add_parser("compare")
    m.add_argument("base")
    m.add_argument("runs", nargs="+")
    a = p.parse_args()
    {"check": check, "compare": compare}[a.cmd](a)


if __name__ == "__main__":
    main()

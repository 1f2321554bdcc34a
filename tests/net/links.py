#!/usr/bin/env python3
"""Simulated hosts joined by emulated links with loss and delay (issue 15).

This machine's kernel has no `netem` qdisc, so the links are emulated in user space:

    links.py hub --hosts 3 --loss 1 --delay-ms 5 --dir DIR [--seed 1] [--subnet 10.77.0]

creates N network namespaces (each held by a `sleep` process), one TAP device in each with the
address SUBNET.i/24 (i = 1..N; multicast routed to it), and joins them with this process: a hub
that reads every Ethernet frame a host sends and hands it to the other hosts (a unicast frame
only to the host that owns its destination MAC once that is learnt, broadcast and multicast to
all), each copy dropped with probability LOSS/100 and delivered DELAY ms later, in order.
A frame between two hosts crosses one emulated link. Writes DIR/host<i>.pid (the holder of
host i's namespace) and DIR/ready once every host is up; on SIGTERM or SIGINT it writes
DIR/stats.json (frames in, delivered and dropped per host), stops the hosts and exits.

Run a command on host i:   nsenter -t "$(cat DIR/host<i>.pid)" -n CMD...

    links.py probe --dir DIR [--from 1] [--to 2] [--count 2000] [--rate 400]

measures the links: UDP datagrams from host FROM to an echo on host TO; prints JSON with the
round trips sent and answered and the one-way delay (half the round trip) p50/p99 in ms.

    links.py selftest

the test of this script (tests/bus/run.sh runs it): three hosts on clean links must answer
every datagram within 1 ms (p50); with 1 % loss and 5 ms delay per link the round trips lost
must be within 5 standard deviations of 2000 x (1 - 0.99^2) = 39.8 and the one-way delay p50
within 5-7 ms.

Must run as root in a network namespace of its own (tests/bus/run.sh makes one): the TAP
devices and every address exist only inside it, so nothing reaches any other network.
Only the standard library is used.
"""

import argparse
import fcntl
import heapq
import json
import math
import os
import random
import select
import signal
import socket
import struct
import subprocess
import sys
import time

TUNSETIFF = 0x400454CA
IFF_TAP = 0x0002
IFF_NO_PI = 0x1000
MAX_FRAME = 65536


def sh(*args):
    subprocess.run(args, check=True)


def in_host(pid, *args):
    sh("nsenter", "-t", str(pid), "-n", *args)


def open_tap(name):
    """A TAP device `name` (Ethernet frames, no packet-info header), non-blocking."""
    fd = os.open("/dev/net/tun", os.O_RDWR | os.O_NONBLOCK)
    fcntl.ioctl(fd, TUNSETIFF, struct.pack("16sH22x", name.encode(), IFF_TAP | IFF_NO_PI))
    return fd


class Host:
    """One simulated host: the namespace holder, its TAP and the hub's counters."""

    def __init__(self, index, subnet):
        self.index = index
        self.name = f"slewtap{index}"
        self.addr = f"{subnet}.{index}"
        self.holder = subprocess.Popen(["unshare", "--net", "--", "sleep", "infinity"])
        self.fd = open_tap(self.name)
        self.frames_in = 0
        self.delivered = 0
        self.dropped = 0
        # wait until the holder runs in its own namespace
        own = os.readlink("/proc/self/ns/net")
        for _ in range(500):
            try:
                if os.readlink(f"/proc/{self.holder.pid}/ns/net") != own:
                    break
            except FileNotFoundError:
                pass
            time.sleep(0.01)
        else:
            raise RuntimeError(f"host {index}: no network namespace of its own")
        pid = self.holder.pid
        sh("ip", "link", "set", self.name, "netns", str(pid))
        in_host(pid, "ip", "link", "set", "lo", "up")
        in_host(pid, "ip", "link", "set", self.name, "up")
        in_host(pid, "ip", "link", "set", self.name, "multicast", "on")
        in_host(pid, "ip", "addr", "add", f"{self.addr}/24", "dev", self.name)
        in_host(pid, "ip", "route", "add", "224.0.0.0/4", "dev", self.name)

    def stats(self):
        return {
            "host": self.index,
            "address": self.addr,
            "frames_sent": self.frames_in,
            "frames_delivered": self.delivered,
            "frames_dropped": self.dropped,
        }


def hub(a):
    os.makedirs(a.dir, exist_ok=True)
    rng = random.Random(a.seed)
    loss = a.loss / 100.0
    delay = a.delay_ms / 1e3
    hosts = []
    running = True

    def stop(*_):
        nonlocal running
        running = False

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    try:
        for i in range(1, a.hosts + 1):
            h = Host(i, a.subnet)
            hosts.append(h)
            with open(os.path.join(a.dir, f"host{i}.pid"), "w") as f:
                f.write(f"{h.holder.pid}\n")
        by_fd = {h.fd: h for h in hosts}
        owner = {}  # MAC -> host
        queue = []  # (due, seq, host, frame): delivered in order of due time
        seq = 0
        with open(os.path.join(a.dir, "ready"), "w") as f:
            f.write(json.dumps({"hosts": [h.addr for h in hosts], "loss_pct": a.loss,
                                "delay_ms": a.delay_ms}) + "\n")
        print(f"links: {a.hosts} hosts up ({', '.join(h.addr for h in hosts)}), "
              f"loss {a.loss} %, delay {a.delay_ms} ms", flush=True)
        while running:
            timeout = 0.2 if not queue else max(0.0, queue[0][0] - time.monotonic())
            try:
                readable, _, _ = select.select(list(by_fd), [], [], timeout)
            except InterruptedError:
                continue
            for fd in readable:
                src = by_fd[fd]
                while True:
                    try:
                        frame = os.read(fd, MAX_FRAME)
                    except (BlockingIOError, InterruptedError):
                        break
                    if len(frame) < 14:
                        continue
                    src.frames_in += 1
                    owner[frame[6:12]] = src
                    dst = frame[0:6]
                    unicast = not dst[0] & 1
                    targets = [owner[dst]] if unicast and dst in owner else hosts
                    due = time.monotonic() + delay
                    for t in targets:
                        if t is src:
                            continue
                        if rng.random() < loss:
                            t.dropped += 1
                            continue
                        seq += 1
                        heapq.heappush(queue, (due, seq, t, frame))
            now = time.monotonic()
            while queue and queue[0][0] <= now:
                _, _, t, frame = heapq.heappop(queue)
                try:
                    os.write(t.fd, frame)
                    t.delivered += 1
                except OSError:
                    t.dropped += 1
    finally:
        with open(os.path.join(a.dir, "stats.json"), "w") as f:
            json.dump({"loss_pct": a.loss, "delay_ms": a.delay_ms,
                       "hosts": [h.stats() for h in hosts]}, f, indent=1)
        for h in hosts:
            h.holder.terminate()
            h.holder.wait()
            os.close(h.fd)


def echo(a):
    """UDP echo (run inside a host by `probe`): answers every datagram until killed."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("0.0.0.0", a.port))
    print("echo ready", flush=True)
    while True:
        data, peer = s.recvfrom(2048)
        s.sendto(data, peer)


def quantile(xs, q):
    """The nearest-rank quantile (the definition of slew's analysis)."""
    xs = sorted(xs)
    return xs[min(len(xs), max(1, math.ceil(q * len(xs)))) - 1] if xs else None


def probe(a):
    def pid(i):
        with open(os.path.join(a.dir, f"host{i}.pid")) as f:
            return f.read().strip()

    with open(os.path.join(a.dir, "ready")) as f:
        addrs = json.loads(f.read())["hosts"]
    srv = subprocess.Popen(["nsenter", "-t", pid(a.to), "-n", sys.executable, __file__, "echo",
                            "--port", str(a.port)], stdout=subprocess.PIPE, text=True)
    try:
        srv.stdout.readline()
        res = subprocess.run(["nsenter", "-t", pid(a.frm), "-n", sys.executable, __file__,
                              "client", "--target", addrs[a.to - 1], "--port", str(a.port),
                              "--count", str(a.count), "--rate", str(a.rate)],
                             check=True, capture_output=True, text=True)
    finally:
        srv.kill()
        srv.wait()
    print(res.stdout, end="")


def client(a):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.setblocking(False)
    sent = {}
    rtts = []
    # the first datagram resolves the echo's MAC (ARP, itself subject to loss): wait for it
    period = 1.0 / a.rate
    t_next = time.monotonic()
    end = None
    i = 0
    while True:
        now = time.monotonic()
        if i < a.count and now >= t_next:
            s.sendto(struct.pack("!Id", i, now), (a.target, a.port))
            sent[i] = now
            i += 1
            t_next += period
            if i == a.count:
                end = now + 1.0 + 4 * max(rtts, default=0.1)
        if end is not None and now >= end:
            break
        r, _, _ = select.select([s], [], [], max(0.0, min(t_next, end or t_next) - now))
        if r:
            data, _ = s.recvfrom(2048)
            k, t0 = struct.unpack("!Id", data)
            if k in sent:
                rtts.append(time.monotonic() - t0)
                del sent[k]
    one_way = [r / 2 * 1e3 for r in rtts]
    print(json.dumps({
        "round_trips": a.count,
        "answered": len(rtts),
        "lost": a.count - len(rtts),
        "one_way_ms_p50": quantile(one_way, 0.5),
        "one_way_ms_p99": quantile(one_way, 0.99),
    }))


def selftest(_a):
    import math
    import tempfile
    bad = []
    for loss, delay in ((0.0, 0.0), (1.0, 5.0)):
        d = tempfile.mkdtemp(prefix="slew-links-")
        hub_p = subprocess.Popen([sys.executable, __file__, "hub", "--hosts", "3", "--loss",
                                  str(loss), "--delay-ms", str(delay), "--dir", d],
                                 stdout=subprocess.DEVNULL)
        try:
            for _ in range(200):
                if os.path.exists(os.path.join(d, "ready")):
                    break
                time.sleep(0.05)
            out = subprocess.run([sys.executable, __file__, "probe", "--dir", d, "--count",
                                  "2000"], check=True, capture_output=True, text=True).stdout
        finally:
            hub_p.terminate()
            hub_p.wait()
        r = json.loads(out)
        n, p_rt = r["round_trips"], 1 - (1 - loss / 100) ** 2
        mean, sd = n * p_rt, math.sqrt(n * p_rt * (1 - p_rt))
        lo, hi = max(0.0, mean - 5 * sd), mean + 5 * sd
        print(f"loss {loss} %, delay {delay} ms: {r['lost']} of {n} round trips lost "
              f"(expected {mean:.1f}, accepted {lo:.1f}..{hi:.1f}), one-way delay p50 "
              f"{r['one_way_ms_p50']:.2f} ms, p99 {r['one_way_ms_p99']:.2f} ms")
        if not lo <= r["lost"] <= hi:
            bad.append(f"loss {loss} %: {r['lost']} round trips lost, not in {lo:.1f}..{hi:.1f}")
        if not delay <= r["one_way_ms_p50"] <= delay + (1.0 if delay == 0 else 2.0):
            bad.append(f"delay {delay} ms: one-way p50 {r['one_way_ms_p50']:.2f} ms")
    if bad:
        print("FAIL:\n  " + "\n  ".join(bad))
        sys.exit(1)
    print("ok: the emulated links lose and delay as asked")


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    h = sub.add_parser("hub", help="make the hosts and forward between them until SIGTERM")
    h.add_argument("--hosts", type=int, default=3)
    h.add_argument("--loss", type=float, default=0.0, help="per-link frame loss, percent")
    h.add_argument("--delay-ms", type=float, default=0.0, help="per-link delay, ms")
    h.add_argument("--dir", required=True)
    h.add_argument("--seed", type=int, default=1)
    h.add_argument("--subnet", default="10.77.0", help="hosts get SUBNET.1 .. SUBNET.N")
    pr = sub.add_parser("probe", help="measure loss and delay between two hosts (UDP echo)")
    pr.add_argument("--dir", required=True)
    pr.add_argument("--from", dest="frm", type=int, default=1)
    pr.add_argument("--to", type=int, default=2)
    pr.add_argument("--count", type=int, default=2000)
    pr.add_argument("--rate", type=float, default=400.0, help="datagrams per second")
    pr.add_argument("--port", type=int, default=7777)
    sub.add_parser("selftest", help="check that the links lose and delay as asked")
    e = sub.add_parser("echo")
    e.add_argument("--port", type=int, default=7777)
    c = sub.add_parser("client")
    c.add_argument("--target", required=True)
    c.add_argument("--port", type=int, default=7777)
    c.add_argument("--count", type=int, default=2000)
    c.add_argument("--rate", type=float, default=400.0)
    a = p.parse_args()
    if getattr(a, "hosts", 1) < 1 or not 0 <= getattr(a, "loss", 0) <= 100 \
            or getattr(a, "delay_ms", 0) < 0:
        p.error("--hosts must be >= 1, --loss within 0..100 (percent), --delay-ms >= 0")
    {"hub": hub, "probe": probe, "echo": echo, "client": client,
     "selftest": selftest}[a.cmd](a)


if __name__ == "__main__":
    main()

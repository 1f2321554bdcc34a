"""Interop check: independent readers decode every message of slew recordings.

For each MCAP file: the Python `mcap` reader with `mcap-ros2-support` decodes every message from
the file's own ros2msg schemas (and the summary's statistics must count them all), and
`rosbags` (AnyReader on the bare .mcap) deserializes every message too.
"""

import sys
from collections import Counter
from pathlib import Path

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader


def check(path: Path) -> None:
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        assert header.profile == "ros2", f"profile {header.profile!r}"
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None, "no summary/statistics"
        counts = Counter()
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            assert schema.encoding == "ros2msg" and channel.message_encoding == "cdr"
            assert "offered_qos_profiles" in channel.metadata
            assert decoded is not None
            counts[channel.topic] += 1
        total = sum(counts.values())
        assert total == summary.statistics.message_count, (total, summary.statistics.message_count)
        assert total > 0, "empty recording"
    n = Counter()
    with AnyReader([path]) as r:
        for conn, _t, raw in r.messages():
            r.deserialize(raw, conn.msgtype)
            n[conn.topic] += 1
    assert n == counts, (n, counts)
    print(f"{path}: {total} messages decoded by mcap-ros2-support and rosbags: {dict(counts)}")


def main() -> int:
    paths = [Path(p) for p in sys.argv[1:]]
    if not paths:
        print("usage: check_mcap.py FILE.mcap...")
        return 2
    for p in paths:
        check(p)
    return 0


if __name__ == "__main__":
    sys.exit(main())

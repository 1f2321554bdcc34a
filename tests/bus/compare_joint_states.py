"""Plant reproduction check with an independent reader (issue 5).

    compare_joint_states.py ORIGINAL.mcap REPRODUCED.mcap

ORIGINAL is a recording of a live run (playback -> plant); REPRODUCED holds the joint states a
fresh `slew plant` (same config, same seed) published while only ORIGINAL's /gimbal/commands
were replayed into it. The plant's simulated time is the setpoint count, so every joint state of
ORIGINAL must be equal, bit for bit, to the one at the same place in REPRODUCED (names,
positions, velocities; header stamps are wall-clock and not compared). Messages are put in
publish order by their DDS sequence number; decoding is done by mcap-ros2-support from the
files' own schemas, not by slew.
"""

import struct
import sys

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

TOPIC_COMMANDS = "/gimbal/commands"
TOPIC_STATES = "/joint_states"


def read(path):
    states, commands = [], 0
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _schema, channel, message, decoded in reader.iter_decoded_messages(
            topics=[TOPIC_COMMANDS, TOPIC_STATES]
        ):
            if channel.topic == TOPIC_COMMANDS:
                commands += 1
            else:
                states.append(
                    (
                        message.sequence,
                        tuple(decoded.name),
                        tuple(decoded.position),
                        tuple(decoded.velocity),
                    )
                )
    states.sort(key=lambda s: s[0])
    return [s[1:] for s in states], commands


def bits(xs):
    return tuple(struct.pack("<d", x) for x in xs)


def main():
    if len(sys.argv) != 3:
        print(__doc__)
        return 2
    original, n_commands = read(sys.argv[1])
    reproduced, _ = read(sys.argv[2])
    if n_commands < 1000 or len(original) < 1000:
        print(f"FAIL: too little to compare ({n_commands} setpoints, {len(original)} states)")
        return 1
    if len(reproduced) != n_commands:
        print(f"FAIL: the fresh plant published {len(reproduced)} states for {n_commands} setpoints")
        return 1
    if not (len(original) <= len(reproduced) <= len(original) + 5):
        print(f"FAIL: {len(original)} recorded states for {n_commands} setpoints")
        return 1
    bad = [
        i
        for i, (a, b) in enumerate(zip(original, reproduced))
        if a[0] != b[0] or bits(a[1]) != bits(b[1]) or bits(a[2]) != bits(b[2])
    ]
    if bad:
        i = bad[0]
        print(f"FAIL: {len(bad)} of {len(original)} joint states differ; first at {i}:")
        print(f"  original   {original[i]}")
        print(f"  reproduced {reproduced[i]}")
        return 1
    print(
        f"plant reproduction: {len(original)} of {len(reproduced)} joint states bit-identical "
        f"({n_commands} setpoints replayed)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Interop check: a Cyclone DDS (Python) participant subscribes the running slew nodes.

Receives /gimbal/commands (std_msgs/msg/Float64MultiArray) and /joint_states
(sensor_msgs/msg/JointState) using the ROS 2 DDS names (rt/..., pkg::msg::dds_::Type_) and
reliable QoS, for --seconds; fails unless at least --min samples of each arrive and decode to
sane values.
"""

import argparse
import math
import sys
import time
from dataclasses import dataclass

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.annotations import final
import cyclonedds.idl.types as t
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration


@final
@dataclass
class MultiArrayDimension(IdlStruct, typename="std_msgs::msg::dds_::MultiArrayDimension_"):
    label: str
    size: t.uint32
    stride: t.uint32


@final
@dataclass
class MultiArrayLayout(IdlStruct, typename="std_msgs::msg::dds_::MultiArrayLayout_"):
    dim: t.sequence[MultiArrayDimension]
    data_offset: t.uint32


@final
@dataclass
class Float64MultiArray(IdlStruct, typename="std_msgs::msg::dds_::Float64MultiArray_"):
    layout: MultiArrayLayout
    data: t.sequence[t.float64]


@final
@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: t.int32
    nanosec: t.uint32


@final
@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time
    frame_id: str


@final
@dataclass
class JointState(IdlStruct, typename="sensor_msgs::msg::dds_::JointState_"):
    header: Header
    name: t.sequence[str]
    position: t.sequence[t.float64]
    velocity: t.sequence[t.float64]
    effort: t.sequence[t.float64]


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--min", type=int, default=100)
    ap.add_argument("--joints", type=int, default=2)
    a = ap.parse_args()

    qos = Qos(
        Policy.Reliability.Reliable(duration(milliseconds=100)),
        Policy.Durability.Volatile,
        Policy.History.KeepLast(64),
    )
    dp = DomainParticipant(0)
    rc = DataReader(dp, Topic(dp, "rt/gimbal/commands", Float64MultiArray), qos=qos)
    rj = DataReader(dp, Topic(dp, "rt/joint_states", JointState), qos=qos)
    n_cmd = n_js = 0
    bad = []
    end = time.monotonic() + a.seconds
    while time.monotonic() < end:
        for s in rc.take(256):
            if not isinstance(s, Float64MultiArray):
                continue
            n_cmd += 1
            if len(s.data) != a.joints or not all(math.isfinite(v) for v in s.data):
                bad.append(f"setpoint {s.data}")
        for s in rj.take(256):
            if not isinstance(s, JointState):
                continue
            n_js += 1
            if len(s.name) != a.joints or len(s.position) != a.joints or s.header.stamp.sec <= 0:
                bad.append(f"joint state {s}")
        time.sleep(0.005)
    print(f"cyclonedds: received {n_cmd} /gimbal/commands, {n_js} /joint_states samples")
    if bad:
        print("malformed samples:", bad[:3])
        return 1
    if n_cmd < a.min or n_js < a.min:
        print(f"expected at least {a.min} of each")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())

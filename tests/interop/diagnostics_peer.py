#!/usr/bin/env python3
"""A foreign reader of `/diagnostics`: Eclipse Cyclone DDS (PyPI `cyclonedds`) with the ROS 2
standard definition of diagnostic_msgs/msg/DiagnosticArray written out here by hand (from
diagnostic_msgs' DiagnosticArray.msg, DiagnosticStatus.msg and KeyValue.msg: `byte level` is an
octet, sequences unbounded), not built from our files. It reads `rt/diagnostics` while a study
runs and prints one line `SUMMARY {json}`: how many arrays it decoded, the levels, status names,
hardware ids and the last `gamma_hat` per hardware id.

Usage: ROS_DOMAIN_ID=N target/pyenv/bin/python tests/interop/diagnostics_peer.py --count 20
Exit status: 0 read --count arrays, 3 timeout, 2 set-up error.
"""

import argparse
import json
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from cyclone_peer import LOOPBACK_CONFIG  # noqa: E402  (the same loopback set-up)


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--count", type=int, default=10)
    p.add_argument("--timeout", type=float, default=120.0)
    args = p.parse_args()
    if not os.environ.get("CYCLONEDDS_URI"):
        os.environ["CYCLONEDDS_URI"] = LOOPBACK_CONFIG
    from cyclonedds.qos import Policy, Qos
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.idl import IdlStruct
    from cyclonedds.idl.types import int32, uint32, uint8, sequence
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic
    from cyclonedds.util import duration

    @dataclass
    class Time_(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
        sec: int32
        nanosec: uint32

    @dataclass
    class Header_(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
        stamp: Time_
        frame_id: str

    @dataclass
    class KeyValue_(IdlStruct, typename="diagnostic_msgs::msg::dds_::KeyValue_"):
        key: str
        value: str

    @dataclass
    class DiagnosticStatus_(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticStatus_"):
        level: uint8
        name: str
        message: str
        hardware_id: str
        values: sequence[KeyValue_]

    @dataclass
    class DiagnosticArray_(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticArray_"):
        header: Header_
        status: sequence[DiagnosticStatus_]

    domain = int(os.environ.get("ROS_DOMAIN_ID", "0"))
    dp = DomainParticipant(domain)
    topic = Topic(dp, "rt/diagnostics", DiagnosticArray_)
    qos = Qos(Policy.Reliability.Reliable(max_blocking_time=duration(seconds=1)),
              Policy.Durability.Volatile, Policy.History.KeepLast(100))
    reader = DataReader(dp, topic, qos=qos)
    print("EVENT ready", flush=True)
    seen = 0
    levels, names, hardware, last_gamma = set(), set(), set(), {}
    deadline = time.monotonic() + args.timeout
    while seen < args.count and time.monotonic() < deadline:
        for m in reader.take(N=100):
            seen += 1
            for s in m.status:
                levels.add(int(s.level))
                names.add(s.name)
                hardware.add(s.hardware_id)
                kv = {k.key: k.value for k in s.values}
                if "gamma_hat" in kv:
                    last_gamma[s.hardware_id] = float(kv["gamma_hat"])
        time.sleep(0.01)
    summary = {"arrays": seen, "levels": sorted(levels), "names": sorted(names),
               "hardware_ids": sorted(hardware), "gamma_hat": last_gamma}
    print("SUMMARY " + json.dumps(summary), flush=True)
    return 0 if seen >= args.count else 3


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""Reads a rosbag2 bag with readers nobody here wrote and prints what they found, as JSON.

    check_bag.py BAG_DIR
    check_bag.py --rewrite SRC_BAG DST_BAG   (copy SRC with the rosbags *writer*: a bag by another tool)

* rosbags (Ternaris): AnyReader with an EMPTY type store, so every type comes from the
  definitions stored in the bag itself; every message is deserialised.
* mcap + mcap-ros2-support (Foxglove): the MCAP file read with the ROS 2 decoder factory, every
  message decoded from the bag's ros2msg schemas.

Output: {"rosbags": {...}, "mcap": {...}} with, per reader, the message count per topic, the sum
of `energy` [J] per turbine_msgs/msg/SampleEnergy topic, the number of wind samples and their
sequence numbers' sum, and the profile/library of the MCAP header. Exit 1 (with the reason on
stderr) when a reader fails.
"""

import json
import pathlib
import sys


def new_tally():
    """Per reader: messages per topic, summed SampleEnergy energy per topic [J], and the count
    and sum of the WindSample sequence numbers."""
    return {"counts": {}, "energy_j": {}, "wind": [0, 0]}


def tally(acc, topic, msgtype, msg):
    acc["counts"][topic] = acc["counts"].get(topic, 0) + 1
    if msgtype == "turbine_msgs/msg/SampleEnergy":
        acc["energy_j"][topic] = acc["energy_j"].get(topic, 0.0) + msg.energy
    if msgtype == "turbine_msgs/msg/WindSample":
        acc["wind"][0] += 1
        acc["wind"][1] += msg.sequence


def with_rosbags(bag):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    acc = new_tally()
    with AnyReader([bag], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        for conn, _t, raw in reader.messages():
            tally(acc, conn.topic, conn.msgtype, reader.deserialize(raw, conn.msgtype))
        acc["types"] = sorted({c.msgtype for c in reader.connections})
    return acc


def with_mcap(bag):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    acc = new_tally()
    acc["header"] = None
    for f in sorted(bag.glob("*.mcap")):
        with open(f, "rb") as stream:
            reader = make_reader(stream, decoder_factories=[DecoderFactory()])
            h = reader.get_header()
            acc["header"] = {"profile": h.profile, "library": h.library}
            for schema, channel, _message, msg in reader.iter_decoded_messages():
                tally(acc, channel.topic, schema.name, msg)
    return acc


def rewrite(src, dst):
    """Writes every message of SRC into a new bag DST with rosbags' own writer (metadata v9,
    MCAP storage, rosbags' schema texts and layout), types from SRC's definitions."""
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    with AnyReader([src], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        store = reader.typestore
        with Writer(dst, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
            out = {}
            for c in reader.connections:
                out[c.id] = writer.add_connection(c.topic, c.msgtype, typestore=store)
            for c, t, raw in reader.messages():
                writer.write(out[c.id], t, raw)
    return 0


def main():
    if len(sys.argv) == 4 and sys.argv[1] == "--rewrite":
        return rewrite(pathlib.Path(sys.argv[2]), pathlib.Path(sys.argv[3]))
    if len(sys.argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    bag = pathlib.Path(sys.argv[1])
    out = {}
    for name, fn in (("rosbags", with_rosbags), ("mcap", with_mcap)):
        try:
            out[name] = fn(bag)
        except Exception as e:  # report which reader failed and why
            print(f"{name} failed on {bag}: {type(e).__name__}: {e}", file=sys.stderr)
            return 1
    print(json.dumps(out, indent=1, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())

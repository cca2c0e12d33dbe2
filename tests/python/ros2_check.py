"""Reads every ROS 2 channel of a skyloop log with the two ROS 2 readers its users have: rosbags
and Foxglove's `mcap-ros2-support` decoders. Each parses the channel's ros2msg schema by ROS 2's
rules and decodes every message's CDR; a schema either refuses (an illegal field name, say)
fails the script.

rosbags reads a log through its type system, as its `AnyReader` does a bag's: the schema
registered with `get_types_from_msg`, each message decoded with `deserialize_cdr`. `AnyReader`
itself opens only files of MCAP's `ros2` profile, which a skyloop log is not: beside its ROS 2
channels it holds the 3D channels in Foxglove's protobuf schemas.

Prints, per topic, its schema, the messages each reader decoded, the first message's field names
and the last message's `header.seq` as each read it (where it has one), as one JSON object.

usage: ros2_check.py LOG
"""

import json
import sys

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.typesys import Stores, get_types_from_msg, get_typestore


def names(msg):
    return sorted(k for k in vars(msg) if k != "__msgtype__")


def main(path):
    out = {}
    store = get_typestore(Stores.EMPTY)
    with open(path, "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages():
            if schema is None or schema.encoding != "ros2msg":
                continue
            t = out.get(channel.topic)
            if t is None:
                store.register(get_types_from_msg(schema.data.decode(), schema.name))
                t = out[channel.topic] = {"schema": schema.name, "rosbags": 0, "mcap_ros2": 0}
            msg = store.deserialize_cdr(message.data, schema.name)
            t.setdefault("fields", names(msg))
            t["rosbags"] += 1
            if hasattr(msg, "header"):
                t["last_seq"] = msg.header.seq
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, _, decoded in reader.iter_decoded_messages(topics=list(out)):
            t = out[channel.topic]
            assert schema.name == t["schema"], (schema.name, t["schema"])
            t["mcap_ros2"] += 1
            if hasattr(decoded, "header"):
                t["mcap_ros2_last_seq"] = decoded.header.seq
    print(json.dumps(out))


if __name__ == "__main__":
    main(sys.argv[1])

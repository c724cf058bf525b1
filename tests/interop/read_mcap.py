#!/usr/bin/env python3
"""Read MCAP recordings with the official readers and print what they contain as JSON.

Uses `mcap` (mcap.reader.make_reader) and `mcap-ros2-support` (mcap_ros2.decoder.DecoderFactory)
only, so it checks that grapple's recordings are readable by third-party tools.

    read_mcap.py [--float-bits] [--max-per-topic N] [--no-messages] FILE.mcap [FILE.mcap ...]

Prints one JSON document on stdout:

    {"files": [{"path", "profile", "library", "statistics": {...},
                "attachments": [{"name", "media_type", "log_time", "create_time", "size", "text"}],
                "metadata": [{"name", "metadata": {...}}],
                "topics": {topic: {"schema", "schema_encoding", "message_encoding", "count"}},
                "messages": [{"topic", "schema", "log_time", "publish_time", "sequence",
                              "data": {field: value, ...}}]}]}

Every message of every topic is decoded (a decode failure exits with status 1); `messages` holds
the decoded values of at most N messages per topic (all by default, none with --no-messages).
With --float-bits every float64 is printed as the integer of its IEEE-754 bit pattern, so a
reader can compare floats exactly without trusting any JSON float parser.
"""

import argparse
import json
import struct
import sys

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory


def to_json(value, float_bits):
    """Converts a decoded ROS 2 message (or field value) into plain JSON values."""
    if hasattr(value, "__slots__"):
        return {name: to_json(getattr(value, name), float_bits) for name in value.__slots__}
    if isinstance(value, bool) or value is None or isinstance(value, (int, str)):
        return value
    if isinstance(value, float):
        if float_bits:
            return struct.unpack("<Q", struct.pack("<d", value))[0]
        return value
    if isinstance(value, (bytes, bytearray)):
        return list(value)
    try:
        return [to_json(v, float_bits) for v in value]
    except TypeError:
        raise TypeError(f"cannot convert {type(value).__name__} to JSON") from None


def read_file(path, float_bits, max_per_topic):
    with open(path, "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        summary = reader.get_summary()
        stats = summary.statistics if summary is not None else None
        out = {
            "path": str(path),
            "profile": header.profile,
            "library": header.library,
            "statistics": None
            if stats is None
            else {
                "message_count": stats.message_count,
                "schema_count": stats.schema_count,
                "channel_count": stats.channel_count,
                "attachment_count": stats.attachment_count,
                "metadata_count": stats.metadata_count,
                "chunk_count": stats.chunk_count,
                "message_start_time": stats.message_start_time,
                "message_end_time": stats.message_end_time,
            },
            "attachments": [],
            "metadata": [],
            "topics": {},
            "messages": [],
        }
        for att in reader.iter_attachments():
            try:
                text = bytes(att.data).decode("utf-8")
            except UnicodeDecodeError:
                text = None
            out["attachments"].append(
                {
                    "name": att.name,
                    "media_type": att.media_type,
                    "log_time": att.log_time,
                    "create_time": att.create_time,
                    "size": len(att.data),
                    "text": text,
                }
            )
        for md in reader.iter_metadata():
            out["metadata"].append({"name": md.name, "metadata": dict(md.metadata)})
        for schema, channel, message, decoded in reader.iter_decoded_messages(
            log_time_order=False
        ):
            topic = out["topics"].setdefault(
                channel.topic,
                {
                    "schema": schema.name if schema is not None else None,
                    "schema_encoding": schema.encoding if schema is not None else None,
                    "message_encoding": channel.message_encoding,
                    "count": 0,
                },
            )
            topic["count"] += 1
            if max_per_topic is None or topic["count"] <= max_per_topic:
                out["messages"].append(
                    {
                        "topic": channel.topic,
                        "schema": schema.name if schema is not None else None,
                        "log_time": message.log_time,
                        "publish_time": message.publish_time,
                        "sequence": message.sequence,
                        "data": to_json(decoded, float_bits),
                    }
                )
        return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("paths", nargs="+", help="MCAP files to read")
    parser.add_argument("--float-bits", action="store_true", help="print float64 as bit patterns")
    parser.add_argument("--max-per-topic", type=int, default=None, metavar="N")
    parser.add_argument("--no-messages", action="store_true", help="counts only, no values")
    args = parser.parse_args(argv)
    limit = 0 if args.no_messages else args.max_per_topic
    files = []
    for path in args.paths:
        try:
            files.append(read_file(path, args.float_bits, limit))
        except Exception as e:  # report which file failed, then fail
            print(f"read_mcap.py: {path}: {type(e).__name__}: {e}", file=sys.stderr)
            return 1
    json.dump({"files": files}, sys.stdout, indent=1, sort_keys=True)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())

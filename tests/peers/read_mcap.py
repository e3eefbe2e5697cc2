"""Reads an MCAP file with the reference Python reader and prints, per channel, the number
of messages and the first message decoded (JSON), as one JSON object on stdout."""

import json
import sys

from mcap.reader import make_reader


def main(path):
    out = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        for schema, channel, message in reader.iter_messages():
            entry = out.setdefault(
                channel.topic,
                {
                    "count": 0,
                    "schema": schema.name,
                    "schema_encoding": schema.encoding,
                    "message_encoding": channel.message_encoding,
                    "first": json.loads(message.data),
                    "first_log_time": message.log_time,
                },
            )
            entry["count"] += 1
        out["_statistics_messages"] = summary.statistics.message_count if summary else None
    print(json.dumps(out))


if __name__ == "__main__":
    main(sys.argv[1])

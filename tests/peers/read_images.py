"""Reads the image channels of an MCAP file with the reference Python reader: every message of
a channel whose schema is foxglove.CompressedImage, its JSON decoded, its base64 data decoded
and read as the image its `format` names (a JPEG's start-of-frame segment, a PNG's header),
and prints one JSON object per channel: the schema, the count, the formats, the image sizes
seen, each message's timestamp and log time, and the log time of the newest vehicle state
before it in the file (where a reader that streams the file meets it), on stdout."""

import base64
import json
import struct
import sys

from mcap.reader import make_reader


def jpeg_size(b):
    """(width, height) of a JPEG from its start-of-frame segment; None if it is not one."""
    if b[:2] != b"\xff\xd8" or b[-2:] != b"\xff\xd9":
        return None
    i = 2
    while i + 9 < len(b):
        marker, length = b[i + 1], struct.unpack(">H", b[i + 2 : i + 4])[0]
        if b[i] == 0xFF and 0xC0 <= marker <= 0xC2:
            height, width = struct.unpack(">HH", b[i + 5 : i + 9])
            return [width, height]
        i += 2 + length
    return None


def png_size(b):
    """(width, height) of a PNG from its IHDR chunk; None if it is not one."""
    if b[:8] != b"\x89PNG\r\n\x1a\n" or b[12:16] != b"IHDR":
        return None
    return list(struct.unpack(">II", b[16:24]))


def main(path):
    out = {}
    state = None
    with open(path, "rb") as f:
        # In the file's order, not sorted by the index.
        for schema, channel, message in make_reader(f).iter_messages(log_time_order=False):
            if channel.topic == "oats/vehicle_state":
                state = message.log_time
            if schema.name != "foxglove.CompressedImage":
                continue
            m = json.loads(message.data)
            data = base64.b64decode(m["data"])
            size = {"jpeg": jpeg_size, "png": png_size}.get(m["format"], lambda _: None)(data)
            entry = out.setdefault(
                channel.topic,
                {
                    "schema": schema.name,
                    "schema_encoding": schema.encoding,
                    "message_encoding": channel.message_encoding,
                    "count": 0,
                    "formats": [],
                    "sizes": [],
                    "stamps": [],
                    "state_before": [],
                },
            )
            entry["count"] += 1
            if m["format"] not in entry["formats"]:
                entry["formats"].append(m["format"])
            if size not in entry["sizes"]:
                entry["sizes"].append(size)
            t = m["timestamp"]
            entry["stamps"].append([t["sec"], t["nsec"], message.log_time])
            entry["state_before"].append(state)
    print(json.dumps(out))


if __name__ == "__main__":
    main(sys.argv[1])

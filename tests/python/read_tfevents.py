"""An independent reader of TensorBoard event files, for stal3d's tests (Debian 12 has no
python3-tensorboard): TFRecord framing with both masked CRC-32C checks, then the protobuf fields of
Event / Summary / Summary.Value / Summary.Image decoded from the wire format.

Usage: read_tfevents.py FILE  ->  JSON on stdout:
  {"file_version": "brain.Event:2",
   "scalars": [{"step": 3, "wall_time": 1.7e9, "tag": "loss/cls", "value": 0.25}, ...],
   "images":  [{"step": 3, "tag": "eval/bev", "width": 480, "height": 422, "colorspace": 3, "bytes": 1234,
                "is_png": true}, ...]}
Exit status 1 with a message on a broken record.
"""
import json
import struct
import sys


def crc32c_table():
    table = []
    for i in range(256):
        c = i
        for _ in range(8):
            c = (c >> 1) ^ 0x82F63B78 if c & 1 else c >> 1
        table.append(c)
    return table


TABLE = crc32c_table()


def crc32c(data):
    c = 0xFFFFFFFF
    for b in data:
        c = TABLE[(c ^ b) & 0xFF] ^ (c >> 8)
    return c ^ 0xFFFFFFFF


def masked(crc):
    return (((crc >> 15) | (crc << 17)) + 0xA282EAD8) & 0xFFFFFFFF


def records(blob):
    at = 0
    while at < len(blob):
        if at + 12 > len(blob):
            raise ValueError("a record header cut at byte %d" % at)
        head = blob[at:at + 8]
        (length,) = struct.unpack("<Q", head)
        (head_crc,) = struct.unpack("<I", blob[at + 8:at + 12])
        if head_crc != masked(crc32c(head)):
            raise ValueError("the length CRC of the record at byte %d does not match" % at)
        data = blob[at + 12:at + 12 + length]
        if len(data) != length or at + 16 + length > len(blob):
            raise ValueError("the record at byte %d is cut short" % at)
        (data_crc,) = struct.unpack("<I", blob[at + 12 + length:at + 16 + length])
        if data_crc != masked(crc32c(data)):
            raise ValueError("the data CRC of the record at byte %d does not match" % at)
        yield data
        at += 16 + length


def varint(buf, at):
    shift = result = 0
    while True:
        b = buf[at]
        at += 1
        result |= (b & 0x7F) << shift
        shift += 7
        if not b & 0x80:
            return result, at


def fields(buf):
    """(field number, wire type, value) of one message; bytes for length-delimited fields."""
    at = 0
    while at < len(buf):
        key, at = varint(buf, at)
        number, wire = key >> 3, key & 7
        if wire == 0:
            value, at = varint(buf, at)
        elif wire == 1:
            value, at = buf[at:at + 8], at + 8
        elif wire == 2:
            n, at = varint(buf, at)
            value, at = buf[at:at + n], at + n
        elif wire == 5:
            value, at = buf[at:at + 4], at + 4
        else:
            raise ValueError("wire type %d" % wire)
        yield number, wire, value


def signed64(v):
    return v - (1 << 64) if v >= 1 << 63 else v


def main(path):
    with open(path, "rb") as f:
        blob = f.read()
    out = {"file_version": None, "scalars": [], "images": []}
    for data in records(blob):
        wall_time, step, summary = 0.0, 0, None
        for number, wire, value in fields(data):
            if number == 1 and wire == 1:
                (wall_time,) = struct.unpack("<d", value)
            elif number == 2 and wire == 0:
                step = signed64(value)
            elif number == 3 and wire == 2:
                out["file_version"] = value.decode()
            elif number == 5 and wire == 2:
                summary = value
        if summary is None:
            continue
        for number, _, value in fields(summary):
            if number != 1:
                continue
            tag, scalar, image = None, None, None
            for n, w, v in fields(value):
                if n == 1:
                    tag = v.decode()
                elif n == 2 and w == 5:
                    (scalar,) = struct.unpack("<f", v)
                elif n == 4:
                    image = {}
                    for m, _, x in fields(v):
                        key = {1: "height", 2: "width", 3: "colorspace", 4: "png"}.get(m)
                        if key:
                            image[key] = x
            if scalar is not None:
                out["scalars"].append({"step": step, "wall_time": wall_time, "tag": tag, "value": scalar})
            if image is not None:
                png = image.get("png", b"")
                out["images"].append({"step": step, "tag": tag, "width": image.get("width"),
                                      "height": image.get("height"), "colorspace": image.get("colorspace"),
                                      "bytes": len(png), "is_png": png[:8] == b"\x89PNG\r\n\x1a\n"})
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    try:
        main(sys.argv[1])
    except (ValueError, IndexError, struct.error) as e:
        print("%s: %s" % (sys.argv[1], e), file=sys.stderr)
        sys.exit(1)

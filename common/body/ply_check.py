#!/usr/bin/env python3
"""Independent PLY reader (standard library only) used by common/body/ply_test.cpp.

Reads a binary little-endian or ASCII PLY of vertices (scalar properties) and faces
(one list property), checks that the file size matches the header exactly and that every
face index is in range, and prints one JSON object: counts, per-label vertex counts,
bounding box, mean vertex and the summed face vertex count.
usage: ply_check.py FILE
"""
import json
import struct
import sys

TYPES = {"char": "b", "int8": "b", "uchar": "B", "uint8": "B", "short": "h", "int16": "h",
         "ushort": "H", "uint16": "H", "int": "i", "int32": "i", "uint": "I", "uint32": "I",
         "float": "f", "float32": "f", "double": "d", "float64": "d"}


def fail(message):
    print(json.dumps({"error": message}))
    sys.exit(1)


def main(path):
    data = open(path, "rb").read()
    end = data.find(b"end_header\n")
    if not data.startswith(b"ply\n") or end < 0:
        fail("not a PLY file")
    header = data[:end].decode("ascii").splitlines()
    body = data[end + len(b"end_header\n"):]
    fmt = None
    elements = []
    for line in header[1:]:
        words = line.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        if words[0] == "format":
            fmt = words[1]
        elif words[0] == "element":
            elements.append({"name": words[1], "count": int(words[2]), "props": []})
        elif words[0] == "property":
            if words[1] == "list":
                elements[-1]["props"].append((words[4], TYPES[words[2]], TYPES[words[3]]))
            else:
                elements[-1]["props"].append((words[2], TYPES[words[1]], None))
    if fmt not in ("binary_little_endian", "ascii"):
        fail("unsupported format %s" % fmt)
    rows = {}
    if fmt == "ascii":
        tokens = body.decode("ascii").split()
        pos = 0
        for element in elements:
            items = []
            for _ in range(element["count"]):
                item = {}
                for name, t, item_type in element["props"]:
                    if item_type is None:
                        item[name] = float(tokens[pos]) if t in "fd" else int(tokens[pos])
                        pos += 1
                    else:
                        n = int(tokens[pos])
                        item[name] = [int(x) for x in tokens[pos + 1:pos + 1 + n]]
                        pos += 1 + n
                items.append(item)
            rows[element["name"]] = items
        if pos != len(tokens):
            fail("%d values left over after the last element" % (len(tokens) - pos))
    else:
        pos = 0
        for element in elements:
            items = []
            for _ in range(element["count"]):
                item = {}
                for name, t, item_type in element["props"]:
                    if item_type is None:
                        (item[name],) = struct.unpack_from("<" + t, body, pos)
                        pos += struct.calcsize(t)
                    else:
                        (n,) = struct.unpack_from("<" + t, body, pos)
                        pos += struct.calcsize(t)
                        item[name] = list(struct.unpack_from("<%d%s" % (n, item_type), body, pos))
                        pos += n * struct.calcsize(item_type)
                items.append(item)
            rows[element["name"]] = items
        if pos != len(body):
            fail("file has %d bytes after the data the header describes" % (len(body) - pos))
    vertices = rows.get("vertex", [])
    faces = rows.get("face", [])
    labels = {}
    for v in vertices:
        if "segment" in v:
            labels[str(v["segment"])] = labels.get(str(v["segment"]), 0) + 1
    corner_count = 0
    for f in faces:
        for i in f["vertex_indices"]:
            if not 0 <= i < len(vertices):
                fail("face index %d out of range" % i)
        corner_count += len(f["vertex_indices"])
    xs = [v["x"] for v in vertices]
    ys = [v["y"] for v in vertices]
    zs = [v["z"] for v in vertices]
    n = max(len(vertices), 1)
    print(json.dumps({
        "format": fmt, "vertices": len(vertices), "faces": len(faces), "corners": corner_count,
        "labels": labels,
        "min": [min(xs), min(ys), min(zs)] if vertices else [],
        "max": [max(xs), max(ys), max(zs)] if vertices else [],
        "mean": [sum(xs) / n, sum(ys) / n, sum(zs) / n],
        "has_normals": bool(vertices) and "nx" in vertices[0],
    }, sort_keys=True))


if __name__ == "__main__":
    main(sys.argv[1])

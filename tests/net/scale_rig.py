#!/usr/bin/env python3
"""Writes a rig file whose cameras are those of another rig at a smaller image size.

  scale_rig.py IN.yaml OUT.yaml WIDTH HEIGHT

Same poses and distortion (distortion acts on normalized coordinates), the pinhole scaled:
fx, cx by WIDTH / width and fy, cy by HEIGHT / height. The net tests film the pool6 scene
through these small cameras so that eight rendered sim cameras fit on two shared cores.
"""
import re
import sys


def main():
    src, dst, width, height = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
    text = open(src).read()
    out, pos = [], 0
    # One camera block per "name:" entry: scale its size and its camera_matrix.
    for m in re.finditer(r"image_width:\s*(\d+)\s*\n\s*image_height:\s*(\d+)", text):
        w, h = int(m.group(1)), int(m.group(2))
        sx, sy = width / w, height / h
        out.append(text[pos:m.start()])
        out.append(m.group(0).replace(f"image_width: {w}", f"image_width: {width}")
                   .replace(f"image_height: {h}", f"image_height: {height}"))
        pos = m.end()
        cm = re.compile(r"(camera_matrix:.*?data:\s*\[)(.*?)(\])", re.S).search(text, pos)
        if not cm:
            sys.exit(f"{src}: camera without camera_matrix after offset {pos}")
        k = [float(v) for v in cm.group(2).replace("\n", " ").split(",")]
        if len(k) != 9:
            sys.exit(f"{src}: camera_matrix with {len(k)} values")
        k[0] *= sx; k[2] *= sx; k[4] *= sy; k[5] *= sy
        out.append(text[pos:cm.start(2)])
        out.append(", ".join(repr(v) for v in k))
        pos = cm.end(2)
    if not out:
        sys.exit(f"{src}: no cameras found")
    out.append(text[pos:])
    open(dst, "w").write("".join(out))


if __name__ == "__main__":
    main()

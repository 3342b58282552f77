#!/usr/bin/env python3
"""Checks `swimcap-process timing` output against the sim cameras' ground truth.

For every frame set and camera: the picked (frame, field) is mapped through the node's
<camera>.frames.csv (media index -> device sequence) to the sim's <camera>.truth.csv (device
sequence -> true capture instant of each field, on the machine's CLOCK_MONOTONIC, which is
the session timebase of a take recorded on one machine). Checks:
  - |residual - true residual| <= --tolerance-us for every filled camera field;
  - the picked field is the truly nearest recorded field of that camera (unless the two
    nearest are within --tie-us of each other), and sets are left empty only when no
    recorded field lies within --max-residual-ms;
  - optionally the dropped frames per camera (--dropped CAM=N) in cameras.csv.
Prints one line per camera (max and mean error) and exits 1 on any failure.

usage: check_frame_sets.py --sets DIR/frame_sets.csv --take TAKE_DIR --truth TRUTH_DIR
                           [--tolerance-us 100] [--tie-us 200] [--max-residual-ms 20]
                           [--cameras-csv DIR/cameras.csv --dropped CAM=N ...]
"""
import argparse
import bisect
import csv
import glob
import os
import sys

ap = argparse.ArgumentParser()
ap.add_argument("--sets", required=True)
ap.add_argument("--take", required=True, help="node folder or take folder of node folders")
ap.add_argument("--truth", required=True)
ap.add_argument("--tolerance-us", type=float, default=100.0)
ap.add_argument("--tie-us", type=float, default=200.0)
ap.add_argument("--max-residual-ms", type=float, default=20.0)
ap.add_argument("--cameras-csv")
ap.add_argument("--dropped", action="append", default=[])
ap.add_argument("--min-sets", type=int, default=10)
ap.add_argument("--period-ns", type=int, default=40000000)
ap.add_argument("--latency-ns", type=int, default=2000000)
ap.add_argument("--plus-delivery-floor", action="store_true",
                help="add each camera's smallest delivery lateness in the truth (wake-up) to the tolerance")
args = ap.parse_args()

failures = []


def fail(msg):
    if len(failures) < 20:
        print("FAIL: " + msg)
    failures.append(msg)


# media index -> device sequence, per camera, from every node folder's frames.csv
frames_csv = glob.glob(os.path.join(args.take, "*.frames.csv")) + glob.glob(os.path.join(args.take, "*", "*.frames.csv"))
seq_of = {}
for path in frames_csv:
    cam = os.path.basename(path)[: -len(".frames.csv")]
    m = {}
    for r in csv.DictReader(open(path)):
        if int(r["index"]) >= 0:
            m[int(r["index"])] = int(r["sequence"])
    seq_of[cam] = m

truth, floor = {}, {}
for cam in seq_of:
    t, late = {}, []
    for r in csv.DictReader(open(os.path.join(args.truth, cam + ".truth.csv"))):
        if r["delivered"] == "1":
            t[int(r["sequence"])] = (int(r["true_capture_ns"]), int(r["true_second_field_ns"]))
            if int(r["sequence"]) in seq_of[cam].values():
                late.append(int(r["true_delivery_ns"]) - int(r["true_capture_ns"]) - args.period_ns - args.latency_ns)
    truth[cam] = t
    floor[cam] = min(late) if late else 0
    print(f"{cam}: delivery wake-up floor in the truth {floor[cam] / 1e3:.1f} us (min over the take's frames)")

rows = list(csv.DictReader(open(args.sets)))
if len(rows) < args.min_sets:
    fail(f"only {len(rows)} frame sets (expected >= {args.min_sets})")
cams = [c[: -len("_frame")] for c in rows[0].keys() if c.endswith("_frame")] if rows else []
for cam in cams:
    if cam not in seq_of:
        fail(f"{cam}: no frames.csv in {args.take}")
        continue
    # every recorded field's true time, sorted
    recorded = sorted((truth[cam][s][f], idx, f) for idx, s in seq_of[cam].items() if s in truth[cam] for f in (0, 1))
    times = [r[0] for r in recorded]
    errors, wrong, checked = [], 0, 0
    tolerance_ns = args.tolerance_us * 1e3 + (floor[cam] if args.plus_delivery_floor else 0)
    for row in rows:
        instant = int(row["instant_ns"])
        frame = int(row[cam + "_frame"])
        k = bisect.bisect_left(times, instant)
        near = sorted((abs(times[j] - instant), j) for j in (k - 1, k) if 0 <= j < len(times))
        best = recorded[near[0][1]]
        if frame < 0:
            if near[0][0] <= args.max_residual_ms * 1e6 - args.tie_us * 1e3:
                fail(f"{cam} set {row['set']}: left empty, but field {best[1]}/{best[2]} is {near[0][0] / 1e6:.3f} ms away")
            continue
        field = int(row[cam + "_field"])
        seq = seq_of[cam].get(frame)
        if seq is None or seq not in truth[cam]:
            fail(f"{cam} set {row['set']}: frame {frame} has no truth")
            continue
        true_residual = truth[cam][seq][field] - instant
        err = int(row[cam + "_residual_ns"]) - true_residual
        errors.append(abs(err))
        if abs(err) > tolerance_ns:
            fail(f"{cam} set {row['set']}: residual {int(row[cam + '_residual_ns']) / 1e6:.4f} ms, truth {true_residual / 1e6:.4f} ms")
        if len(near) > 1 and near[1][0] - near[0][0] < args.tie_us * 1e3:
            continue  # a near tie: either field is fair
        checked += 1
        if (best[1], best[2]) != (frame, field):
            wrong += 1
            fail(f"{cam} set {row['set']}: picked {frame}/{field}, nearest is {best[1]}/{best[2]}")
    if errors:
        print(f"{cam}: {len(errors)} fields, |residual - truth| max {max(errors) / 1e3:.1f} us, "
              f"mean {sum(errors) / len(errors) / 1e3:.1f} us; {checked - wrong}/{checked} picks truly nearest")
    else:
        fail(f"{cam}: no field in any frame set")

if args.cameras_csv:
    rep = {r["camera"]: r for r in csv.DictReader(open(args.cameras_csv))}
    for d in args.dropped:
        cam, n = d.split("=")
        got = int(rep[cam]["dropped_frames"]) if cam in rep else None
        if got != int(n):
            fail(f"{cam}: dropped_frames {got}, expected {n}")
        else:
            print(f"{cam}: dropped_frames {got} as injected")

print("check_frame_sets: " + ("PASS" if not failures else f"{len(failures)} failure(s)"))
sys.exit(1 if failures else 0)

#!/usr/bin/env python3
"""The summary `make demo` prints, and the figures tests/e2e checks: from a processed take
(TAKE/processed/<stage>/stage.json and the evaluate stage's tables) and, for a networked
take, tests/net/analyze_take.py's JSON.

  demo_summary.py --take TAKE [--session analysis.json] [--json out.json]
      [--check tolerances.json]     exit 1 when a figure is outside its tolerance

Tolerances file: {"sync_max_ms": ["<=", 1.0], "iou_worst": [">=", 0.85], ...}: figure names
as in the JSON written by --json; "<=" bounds |figure| from above, ">=" the figure from below.
"""
import argparse
import csv
import json
import os
import sys


def record(take, stage):
    path = os.path.join(take, "processed", stage, "stage.json")
    if not os.path.exists(path):
        return None
    with open(path) as f:
        r = json.load(f)
    return r if r.get("status") == "done" else None


def rows(path):
    if not os.path.exists(path):
        return []
    with open(path) as f:
        return list(csv.DictReader(f))


def in_volume_rmse(take, track):
    """Per joint of the comparison, (RMSE mm, sets) over the sets whose true joint centre lies in
    the track stage's carving volume: ground truth alone decides what was measurable."""
    processed = os.path.join(take, "processed")
    volume = (track or {}).get("options", {}).get("volume")
    truth_rows = rows(os.path.join(processed, "truth", "joints.csv"))
    est_rows = rows(os.path.join(processed, "kinematics", "joints.csv"))
    times = [int(r["time_ns"]) for r in rows(os.path.join(processed, "kinematics", "frame_times.csv"))]
    joints = [r["joint"] for r in rows(os.path.join(processed, "kinematics", "comparison.csv")) if r["joint"] != "overall"]
    if not volume or len(volume) != 6 or not truth_rows or len(est_rows) != len(times) or not joints:
        return {}
    truth = {}
    for r in truth_rows:
        truth[(int(r["scene_time_ns"]), r["joint"])] = [float(r[a]) for a in "xyz"]
    out = {}
    for j in joints:
        sq, n = 0.0, 0
        for t, e in zip(times, est_rows):
            p = truth.get((t, j))
            if p is None or f"{j}_x_m" not in e or not all(volume[i] <= p[i] <= volume[i + 3] for i in range(3)):
                continue
            sq += sum((float(e[f"{j}_{a}_m"]) - p[i]) ** 2 for i, a in enumerate("xyz"))
            n += 1
        if n:
            out[j] = ((sq / n) ** 0.5 * 1000, n)
    return out


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--take", required=True)
    p.add_argument("--session")
    p.add_argument("--json")
    p.add_argument("--check")
    args = p.parse_args()
    take = args.take
    figures = {}
    lines = []

    timing = record(take, "timing")
    if timing is None:
        sys.exit(f"demo_summary: {take}/processed/timing/stage.json missing (run swimcap-process run first)")
    session = None
    if args.session and os.path.exists(args.session):
        with open(args.session) as f:
            session = json.load(f)

    # Clocks and start: the session's online figures and our offline sync error per node.
    ev = os.path.join(take, "processed", "evaluate")
    nodes = {r["node"]: float(r["clock_offset_error_ms"]) for r in rows(os.path.join(ev, "nodes.csv"))}
    lines.append("clocks and start")
    if session:
        figures["start_skew_us"] = session["start_skew_us"]
        lines.append(f"  start skew between nodes (scheduled T0):        {session['start_skew_us']:.1f} us")
        for n in session["nodes"]:
            off = n.get("offset_error_us")
            inj = n.get("injected_offset_ms")
            lines.append(f"  {n['node']}: injected offset {inj:+.1f} ms, drift {n.get('injected_drift_ppm', 0):+.0f} ppm -> "
                         f"online offset error {off:+.1f} us, frames {n['frames']}, timestamp error max "
                         f"{n['ts_error_max_us']:.1f} us, drops {n['drops']}" if off is not None and inj is not None else
                         f"  {n['node']}: frames {n['frames']}, drops {n['drops']}")
            figures[f"node_{n['node']}_offset_error_us"] = off
    for node, err in sorted(nodes.items()):
        lines.append(f"  {node}: camera sync after the offline refit (vs the other nodes): {err * 1000:+.1f} us")
        figures[f"node_{node}_sync_us"] = err * 1000
    drops = sum(c.get("dropped_frames", 0) for c in timing["summary"].get("cameras", []))
    figures["drops"] = drops
    lines.append(f"  dropped frames (all cameras):                    {drops}")

    evaluate = record(take, "evaluate")
    if evaluate:
        s = evaluate["summary"]
        figures["sync_max_ms"] = s.get("max_abs_sync_ms")
        figures["iou_mean"] = s.get("iou_mean")
        figures["iou_worst"] = s.get("iou_min")
        figures["volume_error_pct"] = s.get("volume_error_pct_mean")
        lines.append("silhouettes and hulls")
        lines.append(f"  silhouette IoU vs truth: mean {s['iou_mean']:.3f}, min {s['iou_min']:.3f} "
                     f"({s['iou_samples']} camera pictures)")
        lines.append(f"  hull volume vs the true body in the volume: {s['volume_error_pct_mean']:+.1f} % "
                     f"(sd {s['volume_error_pct_sd']:.1f} %, {s['volume_samples']} sets; a hull from few views over-approximates)")
    kin = record(take, "kinematics")
    track = record(take, "track")
    if kin or track:
        s = kin["summary"] if kin else {}
        lines.append("tracking and kinematics")
        if not kin:
            lines.append("  kinematics did not finish (see the run's error)")
        if track:
            t = track["summary"]
            lines.append(f"  tracked {t['frames']} frame sets, {t['diverged']} with a lost segment, "
                         f"mean residual {t['mean_rms_mm']:.1f} mm")
            figures["track_frames"] = t["frames"]
            figures["track_lost_frames"] = t["diverged"]
        if s.get("overall_rmse_m", -1) >= 0:
            figures["joint_rmse_mm"] = s["overall_rmse_m"] * 1000
            # Coverage: the fraction of frame sets where the joint's segments were tracked (not
            # out of view nor lost); the RMSE is over those sets only (docs/processing.md).
            coverage = {}
            comparison = os.path.join(take, "processed", "kinematics", "comparison.csv")
            if os.path.exists(comparison):
                with open(comparison, newline="") as f:
                    for row in csv.DictReader(f):
                        if row.get("coverage"):
                            coverage[row["joint"]] = float(row["coverage"])
            per = ", ".join(f"{j} {v * 1000:.1f}" + (f" ({coverage[j] * 100:.0f} % of sets)" if j in coverage else "")
                            for j, v in sorted(s.get("joint_rmse_m", {}).items()))
            lines.append(f"  joint-centre RMSE vs truth, over the sets where each joint was tracked: "
                         f"{s['overall_rmse_m'] * 1000:.1f} mm")
            lines.append(f"    {per}; in mm")
            if "overall" in coverage:
                figures["joint_coverage"] = coverage["overall"]
            measurable = in_volume_rmse(take, track)
            if measurable:
                lines.append("  the same over the sets where the true joint lies inside the carving volume (whatever the "
                             "tracker flagged; the arm above the water is not measurable):")
                lines.append("    " + ", ".join(f"{j} {e:.1f} ({n} sets)" for j, (e, n) in sorted(measurable.items()))
                             + "; in mm")
                for j, (e, n) in measurable.items():
                    figures[f"joint_rmse_in_volume_mm_{j}"] = e
    lines.append("wall time per stage")
    total = 0.0
    walls = []
    for stage in ["timing", "truth", "fields", "segment", "hull", "track", "kinematics", "evaluate", "report"]:
        r = record(take, stage)
        if r:
            walls.append(f"{stage} {r['wall_seconds']:.1f}")
            figures[f"wall_{stage}_s"] = r["wall_seconds"]
            total += r["wall_seconds"]
    figures["wall_total_s"] = total
    lines.append("  " + ", ".join(walls) + f" s; total {total:.1f} s for "
                 f"{timing['summary'].get('sets', 0)} frame sets")
    print("\n".join(lines))

    if args.json:
        with open(args.json, "w") as f:
            json.dump(figures, f, indent=2)
    if args.check:
        with open(args.check) as f:
            tolerances = json.load(f)
        bad = []
        for name, (op, bound) in tolerances.items():
            value = figures.get(name)
            if value is None:
                bad.append(f"{name}: missing")
            elif op == "<=" and not abs(value) <= bound:
                bad.append(f"{name} = {value:.4g}, allowed at most {bound}")
            elif op == ">=" and not value >= bound:
                bad.append(f"{name} = {value:.4g}, needs at least {bound}")
            elif op not in ("<=", ">="):
                bad.append(f"{name}: unknown comparison {op!r}")
        for b in bad:
            print("OUT OF TOLERANCE: " + b)
        if bad:
            sys.exit(1)
        print(f"all {len(tolerances)} figures within tolerance")


if __name__ == "__main__":
    main()

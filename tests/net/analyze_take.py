#!/usr/bin/env python3
"""Checks one networked take against the sim ground truth (tests/net, make demo).

For every node of the take folder <nodes_root>/<output_dir>/<node>/ it joins each
camera's <camera>.frames.csv (what was kept, with the session time the node gave each
frame) with the sim backend's ground truth <truth_dir>/<node>/<device>.truth.csv (every
frame the sim camera produced: true capture and true delivery instants on CLOCK_MONOTONIC,
which all namespaces share and which is the session timebase) and reports:
  ts error   recorded session time - true session time of the instant the host stamped
             (the sim's true_delivery_ns), every kept frame (mean, max |.|); the capture
             instant is a frame period + latency earlier and is in the truth file too
  cut        frames kept with true time outside [T0, T1) and frames with true time inside
             that were not kept; only frames within the node's stated uncertainty of T0/T1
             may be on the wrong side (those are counted apart as 'edge')
  lost       truth frames between the first and the last kept frame missing on disk
  start err  where the node placed T0 on the true timeline (= its ts error at T0)
  clock      estimated session-local offset and drift vs the injected truth
The node's own session.json gives its effective T0/T1 (late join, orphan stop). Exit code
1 if any check fails.
"""
import argparse, csv, json, os, sys


def read_truth(path):
    """sequence -> true session time of the frame's host stamp (delivered frames only)."""
    truth = {}
    with open(path) as f:
        for row in csv.DictReader(f):
            if row["delivered"] == "1":
                truth[int(row["sequence"])] = int(row["true_delivery_ns"])
    return truth


def read_frames(path):
    with open(path) as f:
        return [r for r in csv.DictReader(f) if r.get("status")]


def analyze_node(node_dir, node, truth_dir, t0_server, t1_server, args):
    out = {"node": node, "ok": True, "problems": []}
    info = json.load(open(os.path.join(node_dir, "session.json")))
    manifest = json.load(open(os.path.join(node_dir, "manifest.json")))
    t0 = info.get("t0_ns") or t0_server
    t1 = info.get("t1_ns") or t1_server
    if t1 is None:
        t1 = 2**63 - 1
    out.update({"t0_ns": t0, "t1_ns": t1, "stop_reason": info.get("stop_reason"),
                "manifest_state": manifest.get("state"), "triggers": info.get("triggers", "")})
    errs, cams = [], []
    cut_bad = edge = lost = drops = 0
    start_errs = []
    for cam in manifest["cameras"]:
        name = cam["name"]
        rows = read_frames(os.path.join(node_dir, cam["frames_csv"]))
        truth = read_truth(os.path.join(truth_dir, node, f"{cam.get('device_id') or name}.truth.csv"))
        kept = {}
        unc = 0
        for r in rows:
            if r["status"] in ("written", "damaged"):
                seq = int(r["sequence"])
                kept[seq] = int(r["session_ns"])
                unc = max(unc, int(r["uncertainty_ns"] or 0))
            else:
                drops += int(r["count"] or 1)
        cam_errs = [kept[s] - truth[s] for s in kept if s in truth]
        errs += cam_errs
        margin = max(unc, args.edge_floor_us * 1000)
        for s, true_ns in truth.items():
            inside = t0 <= true_ns < t1
            if inside == (s in kept):
                continue
            near = abs(true_ns - t0) <= margin or abs(true_ns - t1) <= margin
            if near:
                edge += 1
            else:
                cut_bad += 1
        if kept:
            lo, hi = min(kept), max(kept)
            lost += sum(1 for s in range(lo, hi + 1) if s not in kept)
            # T0 placement: error of the frames nearest T0 (the mapping there).
            near_t0 = sorted(kept, key=lambda s: abs(truth.get(s, 0) - t0))[:3]
            start_errs += [kept[s] - truth[s] for s in near_t0 if s in truth]
        cams.append({"camera": name, "kept": len(kept), "uncertainty_ns": unc})
    out["cameras"] = cams
    out["frames"] = len(errs)
    out["ts_error_mean_us"] = sum(errs) / len(errs) / 1000 if errs else None
    out["ts_error_max_us"] = max(abs(e) for e in errs) / 1000 if errs else None
    out["start_error_us"] = sum(start_errs) / len(start_errs) / 1000 if start_errs else None
    out["uncertainty_us"] = max((c["uncertainty_ns"] for c in cams), default=0) / 1000
    out.update({"cut_wrong_side": cut_bad, "cut_edge": edge, "lost_on_disk": lost, "drops": drops})
    clock_path = os.path.join(truth_dir, f"{node}.{info['take']}.clock.json")
    if os.path.exists(clock_path):
        c = json.load(open(clock_path))
        true_off = c["true_session_minus_local_ns"]
        out["injected_offset_ms"] = c["injected_offset_ns"] / 1e6
        out["injected_drift_ppm"] = c["injected_drift_ppm"]
        out["offset_error_us"] = (c["online"]["session_minus_local_ns"] - true_off) / 1000
        out["drift_error_ppm"] = c["online"]["drift_ppm"] - c["true_drift_ppm"]
        if c["offline"]["session_minus_local_ns"] is not None:
            out["offline_offset_error_us"] = (c["offline"]["session_minus_local_ns"] - true_off) / 1000
            out["offline_drift_error_ppm"] = c["offline"]["drift_ppm"] - c["true_drift_ppm"]
    if not errs:
        out["problems"].append("no frames kept")
    elif out["ts_error_max_us"] > args.max_ts_error_us:
        out["problems"].append(f"timestamp error {out['ts_error_max_us']:.1f} us > {args.max_ts_error_us} us")
    if cut_bad:
        out["problems"].append(f"{cut_bad} frames on the wrong side of T0/T1")
    if lost:
        out["problems"].append(f"{lost} frames lost on disk")
    if args.expect_state and manifest.get("state") != args.expect_state:
        out["problems"].append(f"manifest state {manifest.get('state')} != {args.expect_state}")
    out["ok"] = not out["problems"]
    return out


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--take-dir", required=True, help="<nodes_root>/<session>/<NNN>_<name>")
    p.add_argument("--truth-dir", required=True)
    p.add_argument("--server-manifest", help="session_manifest.json (else --t0 and the nodes' own T1)")
    p.add_argument("--t0", type=int, help="T0 when the server wrote no manifest (server killed)")
    p.add_argument("--max-ts-error-us", type=float, default=2000)
    p.add_argument("--edge-floor-us", type=float, default=200)
    p.add_argument("--expect-state", default="stopped")
    p.add_argument("--json", help="write the results here")
    args = p.parse_args()
    if args.server_manifest:
        sm = json.load(open(args.server_manifest))
    else:
        sm = {"take": {"id": os.path.basename(args.take_dir.rstrip("/")).split("_")[0],
                       "mode": "scheduled", "t0_ns": args.t0, "t1_ns": None}}
    t0, t1 = sm["take"]["t0_ns"], sm["take"]["t1_ns"]
    results = []
    for node in sorted(os.listdir(args.take_dir)):
        d = os.path.join(args.take_dir, node)
        if os.path.isdir(d) and os.path.exists(os.path.join(d, "session.json")):
            results.append(analyze_node(d, node, args.truth_dir, t0, t1, args))
    # Skew across the nodes that started at the scheduled T0 (not late joiners).
    starts = [r["start_error_us"] for r in results
              if r["start_error_us"] is not None and r["t0_ns"] == t0]
    skew = max(starts) - min(starts) if len(starts) > 1 else 0.0
    print(f"take {sm['take']['id']} ({sm['take']['mode']}): T0 {t0} T1 {t1}, {len(results)} nodes, "
          f"start skew {skew:.1f} us")
    fmt = lambda v, f="{:+.1f}": "-" if v is None else f.format(v)
    for r in results:
        print(f"  {r['node']:<5} offset {fmt(r.get('injected_offset_ms'), '{:+.1f}')} ms inj, "
              f"est err {fmt(r.get('offset_error_us'))} us (offline {fmt(r.get('offline_offset_error_us'))}), "
              f"drift err {fmt(r.get('drift_error_ppm'), '{:+.2f}')} ppm, +- {r['uncertainty_us']:.1f} us | "
              f"frames {r['frames']} ts err mean {fmt(r['ts_error_mean_us'])} max {fmt(r['ts_error_max_us'], '{:.1f}')} us | "
              f"start err {fmt(r['start_error_us'])} us | cut wrong {r['cut_wrong_side']} edge {r['cut_edge']} | "
              f"lost {r['lost_on_disk']} drops {r['drops']} | {r['manifest_state']} {r['stop_reason']} | "
              f"{r['triggers']}" + ("" if r["ok"] else "  FAIL: " + "; ".join(r["problems"])))
    if args.json:
        json.dump({"take": sm["take"], "start_skew_us": skew, "nodes": results}, open(args.json, "w"), indent=2)
    return 0 if results and all(r["ok"] for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())

"""Frame accounting of one camera of one node of one take (tests/chaos).

Three independent views of the same frames are joined:
  ground truth   the sim camera's own record (<ground_truth_dir>/<device>.truth.csv: every
                 frame the camera produced, delivered or lost, with its true capture and
                 true delivery instants on CLOCK_MONOTONIC = the session timebase; the
                 host stamps the delivery, so the recorder's T0/T1 cut and the session_ns
                 it writes refer to the true delivery instant).
  frames.csv     what the recorder says it did with each frame (written / damaged /
                 dropped-device / dropped-queue-full), complete lines only.
  media file     what ffprobe -count_frames (FFmpeg, not our code) decodes from the .mkv.

A captured frame is one the camera produced while this node was recording the take
(effective T0 <= true instant < effective T1, or the kill instant). Each must be
  written   a written/damaged line whose index is inside the media file, or
  dropped   a dropped-* line (reason = its status), or
  lost      no line, with a reason the harness can name from the records: the process was
            SIGKILLed before the frame's line was committed (only frames within
            commit interval + slack before the kill), or the recording of that camera had
            stopped with an error the manifest / session log / node log states (disk full).
Anything else is "unexplained" and fails the scenario. Frames near T0/T1 within the
stated clock uncertainty may fall either side (counted as edge, not as errors).
"""
import csv
import json
import os
import re
import subprocess

PERIOD_NS_DEFAULT = 40_000_000
COMMIT_SLACK_NS = 1_500_000_000  # sync_interval (500 ms) + one queue drain + scheduling on a loaded box


def take_parts(node_dir):
    """The folders one node recorded a take in: the node folder, then part2, part3, ... (a node
    process restarted mid-take continues the take in the next part; capture/recording
    take_recorder.h). Only those that exist, in order."""
    if not os.path.isdir(node_dir):
        return []
    nums = []
    for f in os.listdir(node_dir):
        if re.fullmatch(r"part([2-9]|[1-9][0-9]+)", f) and os.path.isdir(os.path.join(node_dir, f)):
            nums.append(int(f[4:]))
    return [node_dir] + [os.path.join(node_dir, "part%d" % n) for n in sorted(nums)]


def ffprobe_count(path):
    """(ok, frames, message): frames decoded by ffprobe -count_frames."""
    try:
        r = subprocess.run(["ffprobe", "-v", "error", "-count_frames", "-select_streams", "v:0",
                            "-show_entries", "stream=nb_read_frames", "-of", "csv=p=0", path],
                           capture_output=True, text=True, timeout=120)
    except subprocess.TimeoutExpired:
        return False, 0, "ffprobe timed out"
    out = r.stdout.strip().splitlines()
    if r.returncode != 0 or not out:
        return False, 0, (r.stderr.strip() or "no video stream")[:300]
    try:
        return True, int(out[0].strip().rstrip(",")), r.stderr.strip()[:300]
    except ValueError:
        return False, 0, "ffprobe said %r" % out[0]


def read_frames_csv(path):
    """(rows, truncated_tail, error)."""
    try:
        text = open(path, newline="").read()
    except OSError as e:
        return [], False, str(e)
    complete = text[: text.rfind("\n") + 1]
    rows = []
    try:
        for r in csv.DictReader(complete.splitlines()):
            rows.append({"index": int(r["index"]), "status": r["status"], "count": int(r["count"] or 1),
                         "sequence": int(r["sequence"]),
                         "host_ns": int(r["host_ns"]) if r.get("host_ns") else None,
                         "session_ns": int(r["session_ns"]) if r["session_ns"] else None,
                         "uncertainty_ns": int(r["uncertainty_ns"]) if r["uncertainty_ns"] else None})
    except (KeyError, ValueError) as e:
        return rows, complete != text, "%s: unreadable line: %s" % (path, e)
    return rows, complete != text, None


def read_truth(path):
    """The sim backend's <device>.truth.csv: {sequence: (delivered, true delivery ns)}.

    The file is flushed after every frame, before the frame is handed to the recorder, so it
    is complete up to the frame in flight even after kill -9 (a partial last line is left
    out). Frames the camera lost (injected drops) have delivered = 0.
    """
    truth = {}
    if not os.path.exists(path):
        return truth
    text = open(path).read()
    text = text[: text.rfind("\n") + 1]
    for r in csv.DictReader(text.splitlines()):
        try:
            delivered = r["delivered"] == "1"
            truth[int(r["sequence"])] = (delivered, int(r["true_delivery_ns"]) if delivered and r["true_delivery_ns"]
                                         else int(r["true_capture_ns"]))
        except (KeyError, ValueError, TypeError):
            continue
    return truth


class CameraAccount:
    def __init__(self, node, camera, incarnation):
        self.node, self.camera, self.incarnation = node, camera, incarnation
        self.captured = self.written = self.edge = 0
        self.damaged = 0    # written, but flagged incomplete by the camera (missing packets)
        self.dropped = {}   # reason -> frames
        self.lost = {}      # reason -> frames
        self.unexplained = 0
        self.wrong_side = 0
        self.files_total = self.files_valid = 0
        self.media_frames = 0
        self.media_extra = 0  # frames in the media beyond the last frames.csv line (after kill -9)
        self.ts_errors = []
        # Kept frames whose host time lies in a clock-step doubt window the node stated
        # (session.json clock_steps): their session time may be off by the step, and the node
        # said so. Their errors are kept apart from ts_errors.
        self.time_flagged = 0
        self.flagged_errors = []
        self.max_uncertainty_ns = 0  # largest +- bound the node stated for a kept frame
        self.notes = []

    def add(self, bucket, reason, n=1):
        bucket[reason] = bucket.get(reason, 0) + n

    def to_json(self):
        return {k: v for k, v in self.__dict__.items() if k not in ("ts_errors", "flagged_errors")} | {
            "ts_error_max_us": max((abs(e) for e in self.ts_errors), default=0) / 1000,
            "flagged_error_max_us": max((abs(e) for e in self.flagged_errors), default=0) / 1000}


def stop_reasons(texts):
    """Why a camera's recording stopped early, from any record we have (manifest camera
    error, session.json, server session manifest acks, node log), shortened for the table
    (the full statement goes to the notes)."""
    found = []
    for t in texts:
        for m in re.finditer(r"[^\n\"]*(no space|No space|no-space|low-space|ENOSPC|below the low-space|"
                             r"recording \S+ stopped|disconnected|camera error)[^\n\"]*", t or ""):
            line = m.group(0).strip()
            low = line.lower()
            if "no space" in low or "no-space" in low or "enospc" in low:
                short = "disk full (ENOSPC)"
            elif "low-space" in low:
                short = "low space stop"
            elif "disconnected" in low:
                short = "camera disconnected"
            else:
                short = line[:60]
            found.append((short, line[:300]))
    return [s for s, _ in found] and [found[0][0]] + [f[1] for f in found[:3]]


def clock_step_windows(session_info):
    """The local host-time windows [from, to] a node stated for the clock steps its clock
    sync detected during the take (session.json clock_steps)."""
    out = []
    for st in (session_info or {}).get("clock_steps") or []:
        try:
            out.append((int(st["doubt_from_local_ns"]), int(st["doubt_to_local_ns"])))
        except (KeyError, TypeError, ValueError):
            continue
    return out


def account_camera(node_id, camera, incarnation, take_dir, truth_dir, window, kill_ns=None,
                   period_ns=PERIOD_NS_DEFAULT, extra_reason_texts=(), edge_floor_ns=1_000_000,
                   doubt_windows=()):
    """Accounts one camera of one node incarnation. `window` = (t0_ns, t1_ns or None).
    doubt_windows: clock_step_windows() of the node's session.json."""
    acc = CameraAccount(node_id, camera, incarnation)
    manifest = None
    mpath = os.path.join(take_dir, "manifest.json")
    if os.path.exists(mpath):
        try:
            manifest = json.load(open(mpath))
        except ValueError as e:
            acc.notes.append("manifest.json unreadable: %s" % e)
    cam_m = None
    if manifest:
        cam_m = next((c for c in manifest.get("cameras", []) if c.get("name") == camera), None)
    csv_name = (cam_m or {}).get("frames_csv") or "%s.frames.csv" % camera
    rows, truncated, err = read_frames_csv(os.path.join(take_dir, csv_name))
    if err:
        acc.notes.append(err)
    if truncated:
        acc.notes.append("frames.csv ends inside a line (partial line ignored)")

    # Media files: every one must open; written lines must point inside them.
    files = (cam_m or {}).get("files") or sorted(f for f in os.listdir(take_dir)
                                                  if f.startswith(camera + ".") and f.endswith((".mkv", ".dv")))
    for f in files:
        acc.files_total += 1
        ok, n, msg = ffprobe_count(os.path.join(take_dir, f))
        if ok:
            acc.files_valid += 1
            acc.media_frames += n
        else:
            acc.notes.append("%s does not open: %s" % (f, msg))
    if not files:
        acc.notes.append("no media file")

    device = (cam_m or {}).get("device_id") or camera
    truth = read_truth(os.path.join(truth_dir, "%s.truth.csv" % device))
    if not truth:
        acc.notes.append("no ground truth in %s" % truth_dir)
    t0, t1 = window
    end = kill_ns if kill_ns is not None else t1

    # frames.csv by sequence.
    kept, dropped_seq = {}, {}
    max_index = -1
    for r in rows:
        if r["status"] in ("written", "damaged"):
            kept[r["sequence"]] = r
            max_index = max(max_index, r["index"])
        else:
            for s in range(r["sequence"], r["sequence"] + max(1, r["count"])):
                dropped_seq[s] = r["status"]
    if max_index + 1 > acc.media_frames and acc.files_valid == acc.files_total:
        acc.notes.append("frames.csv names media index %d but the media holds %d frames" % (max_index, acc.media_frames))
        acc.unexplained += max_index + 1 - acc.media_frames
    acc.media_extra = max(0, acc.media_frames - (max_index + 1))

    last_seq = max(list(kept) + list(dropped_seq) + [-1])
    unc = max([r["uncertainty_ns"] or 0 for r in kept.values()] + [0])
    acc.max_uncertainty_ns = unc
    margin = max(unc, edge_floor_ns)
    last_commit_ns = max((truth[s][1] for s in list(kept) + list(dropped_seq) if s in truth), default=None)
    reasons = stop_reasons([json.dumps(cam_m) if cam_m else ""] + list(extra_reason_texts))
    stopped_at = (cam_m or {}).get("last_session_ns") if (cam_m or {}).get("status") == "error" else None

    for s, (delivered, inst) in sorted(truth.items()):
        inside = inst >= t0 and (end is None or inst < end)
        near = abs(inst - t0) <= margin or (end is not None and abs(inst - end) <= margin)
        if s in kept:
            host = kept[s].get("host_ns")
            flagged = host is not None and any(a <= host <= b for a, b in doubt_windows)
            if not inside and not near and not flagged:
                acc.wrong_side += 1
                continue
            acc.captured += 1
            acc.written += 1
            if kept[s]["status"] == "damaged":
                acc.damaged += 1
            if kept[s]["session_ns"] is not None:
                if flagged:
                    acc.time_flagged += 1
                    acc.flagged_errors.append(kept[s]["session_ns"] - inst)
                else:
                    acc.ts_errors.append(kept[s]["session_ns"] - inst)
            continue
        if not inside:
            continue
        if near:
            acc.edge += 1
            continue
        acc.captured += 1
        if s in dropped_seq:
            acc.add(acc.dropped, dropped_seq[s])
            continue
        if not delivered:
            # Lost by the camera itself; the recorder writes its dropped-device line with the
            # next delivered frame, so only a loss after the last line may have none.
            if s > last_seq:
                acc.add(acc.lost, "lost by the camera after its last frame")
            else:
                acc.unexplained += 1
            continue
        # Lost: say why, or fail.
        if kill_ns is not None and inst >= kill_ns - COMMIT_SLACK_NS and (last_commit_ns is None or inst > last_commit_ns - period_ns):
            acc.add(acc.lost, "uncommitted at SIGKILL")
        elif reasons and (stopped_at is None or inst >= stopped_at) and (last_commit_ns is None or inst > last_commit_ns):
            acc.add(acc.lost, "recording stopped: " + reasons[0])
        else:
            acc.unexplained += 1
    if acc.unexplained:
        acc.notes.append("%d frames neither written, dropped nor lost for a stated reason" % acc.unexplained)
    if any(k.startswith("recording stopped") for k in acc.lost) and len(reasons) > 1:
        acc.notes.append("why: " + reasons[1])
    if acc.wrong_side:
        acc.notes.append("%d frames kept outside [T0, T1) beyond the clock uncertainty" % acc.wrong_side)
    return acc


def account_sequence_camera(node_id, camera, take_dir, extra_reason_texts=()):
    """A camera without ground truth (the fake GigE camera): its device sequence is the
    record. Every sequence between the first and the last line must have exactly one line
    (written, damaged or a dropped-* run); written lines must be inside the media file."""
    acc = CameraAccount(node_id, camera, 0)
    mpath = os.path.join(take_dir, "manifest.json")
    cam_m = None
    if os.path.exists(mpath):
        try:
            cam_m = next((c for c in json.load(open(mpath)).get("cameras", []) if c.get("name") == camera), None)
        except ValueError as e:
            acc.notes.append("manifest.json unreadable: %s" % e)
    rows, truncated, err = read_frames_csv(os.path.join(take_dir, (cam_m or {}).get("frames_csv")
                                                        or "%s.frames.csv" % camera))
    if err:
        acc.notes.append(err)
    files = (cam_m or {}).get("files") or sorted(f for f in os.listdir(take_dir)
                                                  if f.startswith(camera + ".") and f.endswith(".mkv"))
    for f in files:
        acc.files_total += 1
        ok, n, msg = ffprobe_count(os.path.join(take_dir, f))
        if ok:
            acc.files_valid += 1
            acc.media_frames += n
        else:
            acc.notes.append("%s does not open: %s" % (f, msg))
    seen = {}
    max_index = -1
    for r in rows:
        for s in range(r["sequence"], r["sequence"] + (max(1, r["count"]) if r["status"].startswith("dropped") else 1)):
            if s in seen:
                acc.notes.append("sequence %d has two lines" % s)
                acc.unexplained += 1
            seen[s] = r["status"]
        if r["status"] in ("written", "damaged"):
            max_index = max(max_index, r["index"])
    if seen:
        for s in range(min(seen), max(seen) + 1):
            acc.captured += 1
            st = seen.get(s)
            if st in ("written", "damaged"):
                acc.written += 1
                if st == "damaged":
                    acc.damaged += 1
            elif st:
                acc.add(acc.dropped, st)
            else:
                acc.unexplained += 1
    if max_index + 1 > acc.media_frames:
        acc.notes.append("frames.csv names media index %d but the media holds %d frames" % (max_index, acc.media_frames))
        acc.unexplained += max_index + 1 - acc.media_frames
    reasons = stop_reasons([json.dumps(cam_m) if cam_m else ""] + list(extra_reason_texts))
    acc.camera_stop_reason = reasons[0] if reasons else None
    return acc

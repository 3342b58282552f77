#!/usr/bin/env python3
"""Tests of the frame accounting itself (tests/chaos/reconcile.py), on synthetic take
folders: a real Matroska file made by ffmpeg, a frames.csv and a sim truth file written
here. Proves the reconciler notices what the fault matrix relies on it to notice: a frame
with no line, a line pointing past the media, a corrupt media file, a frame kept outside
[T0, T1), that kill -9 losses are only excused close to the kill, that a session time off
by a clock step is excused only inside the doubt window the node stated, and that a GigE
frame filed twice (under its neighbour's sequence) is caught. No root needed.
"""
import os
import shutil
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from reconcile import account_camera, account_sequence_camera, ffprobe_count  # noqa: E402

FAILURES = []
PERIOD = 40_000_000
T0 = 10_000_000_000


def check(cond, what):
    print(("  ok   " if cond else "  FAIL ") + what)
    if not cond:
        FAILURES.append(what)


def make_mkv(path, frames):
    subprocess.run(["ffmpeg", "-v", "error", "-y", "-f", "lavfi", "-i", "testsrc=size=32x24:rate=25",
                    "-frames:v", str(frames), "-c:v", "ffv1", path], check=True, timeout=60)


def write_take(folder, kept, dropped=(), frames_in_media=None, truth_range=(0, 50), undelivered=(), time_error=None):
    """Truth for sequences in truth_range (delivery = T0 + (s - 5) * PERIOD + 1 ms); frames.csv
    written lines for `kept` (media indices in order), dropped-queue-full lines for `dropped`."""
    os.makedirs(folder, exist_ok=True)
    truth = os.path.join(folder, "truth")
    os.makedirs(truth, exist_ok=True)
    inst = lambda s: T0 + (s - 5) * PERIOD + 1_000_000  # noqa: E731
    with open(os.path.join(truth, "cam.truth.csv"), "w") as f:
        f.write("index,sequence,delivered,true_capture_ns,true_second_field_ns,scene_time_ns,device_time_ns,"
                "true_delivery_ns,host_time_ns\n")
        for s in range(*truth_range):
            d = s not in undelivered
            f.write("%d,%d,%d,%d,%d,0,0,%s,%s\n" % (s, s, 1 if d else 0, inst(s) - PERIOD, inst(s) - PERIOD,
                                                   inst(s) if d else "", inst(s) if d else ""))
    with open(os.path.join(folder, "cam.frames.csv"), "w") as f:
        f.write("index,status,count,segment,sequence,device_ns,host_ns,session_ns,uncertainty_ns,flags\n")
        lines = sorted([(s, "w") for s in kept] + [(s, "q") for s in dropped])
        i = 0
        for s, kind in lines:
            if kind == "w":
                err = (time_error or {}).get(s, 300_000)
                f.write("%d,written,1,0,%d,0,%d,%d,20000,0\n" % (i, s, inst(s), inst(s) + err))
                i += 1
            else:
                f.write("-1,dropped-queue-full,1,0,%d,0,%d,%d,20000,0\n" % (s, inst(s), inst(s)))
    make_mkv(os.path.join(folder, "cam.mkv"), len(kept) if frames_in_media is None else frames_in_media)
    return truth


def main():
    if not shutil.which("ffmpeg") or not shutil.which("ffprobe"):
        print("SKIP: ffmpeg/ffprobe not installed")
        return 77
    tmp = tempfile.mkdtemp(prefix="swimcap-reconcile-")
    try:
        t1 = T0 + 40 * PERIOD  # sequences 5..44 are inside [T0, T1)
        inside = list(range(5, 45))

        print("-- a clean take: every frame written")
        d = os.path.join(tmp, "clean")
        truth = write_take(d, inside)
        a = account_camera("n1", "cam", 0, d, truth, (T0, t1))
        check(a.captured == 40 and a.written == 40 and a.unexplained == 0, "40 captured, 40 written, 0 unexplained "
              "(got %d/%d/%d)" % (a.captured, a.written, a.unexplained))
        check(a.files_valid == a.files_total == 1 and a.media_frames == 40, "media opens with 40 frames")
        check(max(abs(e) for e in a.ts_errors) == 300_000, "timestamp error measured against the truth (300 us)")

        print("-- a frame silently missing")
        d = os.path.join(tmp, "missing")
        truth = write_take(d, [s for s in inside if s != 20])
        a = account_camera("n1", "cam", 0, d, truth, (T0, t1))
        check(a.unexplained == 1, "the frame without a line is unexplained (%d)" % a.unexplained)

        print("-- queue-full drops and a camera loss")
        d = os.path.join(tmp, "dropped")
        truth = write_take(d, [s for s in inside if s not in (10, 11, 44)], dropped=(10, 11), undelivered=(44,))
        a = account_camera("n1", "cam", 0, d, truth, (T0, t1))
        check(a.dropped.get("dropped-queue-full") == 2 and a.unexplained == 0,
              "two dropped-queue-full lines counted as dropped (%s)" % a.dropped)
        check(sum(a.lost.values()) == 1, "a camera loss after the last frame is lost by the camera (%s)" % a.lost)
        d = os.path.join(tmp, "gap_unrecorded")
        truth = write_take(d, [s for s in inside if s != 12], undelivered=(12,))
        a = account_camera("n1", "cam", 0, d, truth, (T0, t1))
        check(a.unexplained == 1, "a camera loss followed by frames but without a dropped-device line is "
              "unexplained (%d)" % a.unexplained)

        print("-- a written line beyond the media")
        d = os.path.join(tmp, "short_media")
        truth = write_take(d, inside, frames_in_media=30)
        a = account_camera("n1", "cam", 0, d, truth, (T0, t1))
        check(a.unexplained == 10, "10 lines point past the 30-frame media (%d)" % a.unexplained)

        print("-- a corrupt media file")
        d = os.path.join(tmp, "corrupt")
        truth = write_take(d, inside)
        with open(os.path.join(d, "cam.mkv"), "r+b") as f:
            f.write(b"\0" * 64)
        a = account_camera("n1", "cam", 0, d, truth, (T0, t1))
        check(a.files_valid == 0 and a.files_total == 1, "the file does not open (%d/%d)" % (a.files_valid, a.files_total))
        check(not ffprobe_count(os.path.join(d, "cam.mkv"))[0], "ffprobe_count says so")

        print("-- a frame kept outside [T0, T1)")
        d = os.path.join(tmp, "outside")
        truth = write_take(d, inside + [47])
        a = account_camera("n1", "cam", 0, d, truth, (T0, t1))
        check(a.wrong_side == 1, "frame 47 (after T1) counted on the wrong side (%d)" % a.wrong_side)

        print("-- kill -9: only the frames just before the kill are excused")
        d = os.path.join(tmp, "killed")
        kill = T0 + 30 * PERIOD
        truth = write_take(d, list(range(5, 28)))  # 28..34 in truth, no lines: uncommitted at the kill
        a = account_camera("n1", "cam", 0, d, truth, (T0, None), kill_ns=kill)
        check(a.lost.get("uncommitted at SIGKILL") == 7 and a.unexplained == 0,
              "7 uncommitted frames lost at the kill (%s, unexplained %d)" % (a.lost, a.unexplained))
        d = os.path.join(tmp, "killed_gap")
        truth = write_take(d, [s for s in range(5, 28) if s != 8])
        a = account_camera("n1", "cam", 0, d, truth, (T0, None), kill_ns=kill)
        check(a.unexplained == 1, "a hole long before the kill is not excused (%d)" % a.unexplained)

        print("-- a clock step: session times off by 1 s, excused only inside the node's doubt window")
        d = os.path.join(tmp, "clock_step")
        stepped = {s: 1_000_000_000 for s in range(20, 31)}  # frames 20..30 mapped with the pre-step map
        truth = write_take(d, inside, time_error=stepped)
        inst = lambda s: T0 + (s - 5) * PERIOD + 1_000_000  # noqa: E731  (host_ns = true instant here)
        window = [(inst(18), inst(32))]
        a = account_camera("n1", "cam", 0, d, truth, (T0, t1), doubt_windows=window)
        check(a.time_flagged == 15 and max(abs(e) for e in a.ts_errors) == 300_000 and a.unexplained == 0,
              "15 frames in the window (18..32) flagged, the others within 300 us (%d flagged, max %d ns)"
              % (a.time_flagged, max(abs(e) for e in a.ts_errors)))
        check(max(abs(e) for e in a.flagged_errors) == 1_000_000_000, "the flagged frames' 1 s error is kept apart")
        a = account_camera("n1", "cam", 0, d, truth, (T0, t1), doubt_windows=[(inst(18), inst(25))])
        check(max(abs(e) for e in a.ts_errors) == 1_000_000_000,
              "a frame off by the step outside the stated window counts as a timestamp error")
        a = account_camera("n1", "cam", 0, d, truth, (T0, t1))
        check(a.time_flagged == 0 and max(abs(e) for e in a.ts_errors) == 1_000_000_000, "no window, no excuse")

        print("-- a GigE frame filed under its neighbour's sequence and also counted as a device drop")
        d = os.path.join(tmp, "gige_twice")
        os.makedirs(d, exist_ok=True)
        with open(os.path.join(d, "cam.frames.csv"), "w") as f:
            f.write("index,status,count,segment,sequence,device_ns,host_ns,session_ns,uncertainty_ns,flags\n")
            f.write("0,written,1,0,5,,1,1,0,0\n1,written,1,0,6,,2,2,0,0\n2,damaged,1,0,6,,3,3,0,6\n"
                    "-1,dropped-device,1,0,7,,,,,0\n3,written,1,0,8,,4,4,0,0\n")
        make_mkv(os.path.join(d, "cam.mkv"), 4)
        a = account_sequence_camera("n1", "cam", d)
        check(a.unexplained == 1 and any("two lines" in n for n in a.notes),
              "sequence 6 with two lines is unexplained (%d, %s)" % (a.unexplained, a.notes))

        print("-- a camera without ground truth: its device sequence")
        d = os.path.join(tmp, "gige")
        write_take(d, [s for s in inside if s not in (9, 30)], dropped=(30,))
        a = account_sequence_camera("n1", "cam", d)
        check(a.unexplained == 1 and a.dropped.get("dropped-queue-full") == 1,
              "a sequence with no line is unexplained, the dropped one is not (%d, %s)" % (a.unexplained, a.dropped))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print("reconcile: %d failure(s)" % len(FAILURES))
    return 1 if FAILURES else 0


if __name__ == "__main__":
    sys.exit(main())

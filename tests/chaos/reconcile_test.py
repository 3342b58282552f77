#!/usr/bin/env python3
"""Tests of the frame accounting itself (tests/chaos/reconcile.py), on synthetic take
folders: a real Matroska file made by ffmpeg, a frames.csv and a sim truth file written
here. Proves the reconciler notices what the fault matrix relies on it to notice: a frame
with no line, a line pointing past the media, a corrupt media file, a frame kept outside
[T0, T1), and that kill -9 losses are only excused close to the kill. No root needed.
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


def write_take(folder, kept, dropped=(), frames_in_media=None, truth_range=(0, 50), undelivered=()):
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
                f.write("%d,written,1,0,%d,0,%d,%d,20000,0\n" % (i, s, inst(s), inst(s) + 300_000))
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

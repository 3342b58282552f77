#!/usr/bin/env python3
"""End-to-end tests of `swimcap-client record` as a separate process, checked with ffprobe
(an independent reader): frame counts, frames.csv vs media, manifest drop counts, and
crash safety after kill -9 mid-take. Cameras: the built-in testpattern backend always; the
sim backend and the aravis backend against arv-fake-gv-camera-0.8 when this build has them
(printed SKIP otherwise).

usage: record_e2e.py SWIMCAP_CLIENT [--long]
"""
import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time

CLIENT = sys.argv[1]
LONG = "--long" in sys.argv
FAILURES = []


def check(cond, what):
    print(("  ok   " if cond else "  FAIL ") + what)
    if not cond:
        FAILURES.append(what)


def ffprobe_frames(path):
    """(codec, frame count, [pts seconds]) as ffprobe sees the file; None if unreadable."""
    r = subprocess.run(["ffprobe", "-v", "error", "-select_streams", "v:0", "-show_entries",
                        "packet=pts_time:stream=codec_name", "-of", "json", path],
                       capture_output=True, text=True, timeout=60)
    if r.returncode != 0:
        print("    ffprobe:", r.stderr.strip()[:400])
        return None
    j = json.loads(r.stdout)
    pts = [float(p["pts_time"]) for p in j.get("packets", []) if p.get("pts_time") not in (None, "N/A")]
    codec = j["streams"][0]["codec_name"] if j.get("streams") else None
    return codec, len(j.get("packets", [])), pts


def read_csv(path):
    """frames.csv rows as dicts; a partial last line (crash) is left out."""
    with open(path, newline="") as f:
        text = f.read()
    complete = text[: text.rfind("\n") + 1]
    rows = list(csv.DictReader(complete.splitlines()))
    return rows, complete != text


def write_config(folder, cameras, extra=""):
    path = os.path.join(folder, "node.toml")
    with open(path, "w") as f:
        f.write('[node]\nname = "node1"\noutput_root = "%s"\nreserve_mib = 16\n%s\n' % (os.path.join(folder, "takes"), extra))
        for c in cameras:
            f.write("[[cameras]]\n")
            for k, v in c.items():
                if k != "options":
                    f.write('%s = %s\n' % (k, json.dumps(v)))
            if c.get("options"):
                f.write("[cameras.options]\n")
                for k, v in c["options"].items():
                    f.write('%s = %s\n' % (k, json.dumps(v)))
    return path


def backends():
    tmp = tempfile.mkdtemp(prefix="swimcap_e2e_list_")
    try:
        cfg = write_config(tmp, [{"name": "x", "backend": "testpattern"}])
        out = subprocess.run([CLIENT, "record", "--config", cfg, "--list"], capture_output=True, text=True, timeout=60).stdout
        return {line.split()[1].rstrip(":") for line in out.splitlines() if line.startswith("backend ")}, out
    finally:
        shutil.rmtree(tmp)


def check_take(folder, expect):
    """expect: camera -> dict(frames=N or None, device_drops=bool)."""
    manifest = json.load(open(os.path.join(folder, "manifest.json")))
    check(manifest["state"] == "stopped", "manifest state is stopped (%s)" % manifest["state"])
    check(manifest["clock"]["mapping"] == "identity", "standalone clock mapping is recorded as identity")
    for cam in manifest["cameras"]:
        name = cam["name"]
        e = expect[name]
        rows, partial = read_csv(os.path.join(folder, cam["frames_csv"]))
        check(not partial, "%s: frames.csv complete" % name)
        in_media = [r for r in rows if r["status"] in ("written", "damaged")]
        media = 0
        pts = []
        for fname in cam["files"]:
            probe = ffprobe_frames(os.path.join(folder, fname))
            check(probe is not None, "%s: ffprobe reads %s" % (name, fname))
            if probe:
                media += probe[1]
                pts += probe[2]
        check(media == len(in_media) == cam["frames_written"],
              "%s: ffprobe frames %d == frames.csv %d == manifest %d" % (name, media, len(in_media), cam["frames_written"]))
        dropped = sum(int(r["count"]) for r in rows if r["status"] == "dropped-device")
        qfull = sum(1 for r in rows if r["status"] == "dropped-queue-full")
        check(dropped == cam["drops"]["device"] and qfull == cam["drops"]["queue_full"],
              "%s: drops in frames.csv (%d device, %d queue-full) match the manifest" % (name, dropped, qfull))
        total = len(in_media) + dropped + qfull
        # Every device sequence number from the first frame to the last is on a line.
        seqs = [(int(r["sequence"]), int(r["count"])) for r in rows if r["sequence"] != ""]
        if seqs:
            first, last = min(q for q, _ in seqs), max(q + n for q, n in seqs) - 1
            check(total == last - first + 1, "%s: %d frames accounted for == device sequence numbers %d..%d" %
                  (name, total, first, last))
        if e.get("frames") is not None:
            check(abs(total - e["frames"]) <= 1, "%s: %d frames accounted for, expected %d +- 1" % (name, total, e["frames"]))
        if e.get("min_frames") is not None:
            check(total >= e["min_frames"], "%s: %d frames accounted for, at least %d expected" % (name, total, e["min_frames"]))
        if e.get("device_drops"):
            check(dropped > 0, "%s: injected device drops appear (%d)" % (name, dropped))
        else:
            check(dropped == 0 and qfull == 0, "%s: no drops where none were injected" % name)
        if cam["container"] == "matroska" and pts:
            # PTS is session time (ms in Matroska): frame i's PTS matches its csv line, except
            # that the recorder keeps PTS at least 1 ms apart (camera_recorder.cpp): a frame
            # delivered within 1 ms of the previous one (a fake camera catching up under load)
            # gets the previous PTS + 1 ms.
            worst, prev = 0.0, None
            for p, r in zip(pts, in_media):
                want = int(r["session_ns"]) / 1e9
                if prev is not None and want < prev + 0.001:
                    want = prev + 0.001
                worst = max(worst, abs(p - want))
                prev = p
            check(worst <= 0.0011, "%s: media PTS == frames.csv session time (worst %.4f s)" % (name, worst))


def run_take(folder, cameras, seconds, take="t1", extra="", want_stderr=False):
    cfg = write_config(folder, cameras, extra)
    r = subprocess.run([CLIENT, "record", "--config", cfg, "--take", take, "--seconds", str(seconds)],
                       capture_output=True, text=True, timeout=seconds + 60)
    print("    " + r.stdout.strip().replace("\n", "\n    "))
    if r.returncode != 0:
        print("    stderr:", r.stderr.strip()[:2000])
    if want_stderr:
        return r.returncode, os.path.join(folder, "takes", take, "node1"), r.stderr
    return r.returncode, os.path.join(folder, "takes", take, "node1")


def test_testpattern_and_sim(have):
    print("== record testpattern%s cameras" % (" + sim" if "sim" in have else ""))
    tmp = tempfile.mkdtemp(prefix="swimcap_e2e_")
    try:
        seconds = 10 if LONG else 3
        cams = [
            {"name": "tp0", "backend": "testpattern", "device": "0", "pixel_format": "yuv420p", "width": 720,
             "height": 576, "fps": 25, "field_order": "bottom-first"},
            {"name": "tpdrop", "backend": "testpattern", "device": "1", "pixel_format": "gray", "width": 320,
             "height": 240, "fps": 50, "options": {"drop_every": "10"}},
            {"name": "tpdv", "backend": "testpattern", "device": "0", "pixel_format": "dv", "width": 720,
             "height": 576, "fps": 25, "field_order": "bottom-first"},
        ]
        expect = {"tp0": {"frames": 25 * seconds}, "tpdrop": {"frames": 50 * seconds, "device_drops": True},
                  "tpdv": {"frames": 25 * seconds}}
        if "sim" in have:
            # Small frames so live rendering keeps up on a shared 2-core machine.
            cams.append({"name": "sim0", "backend": "sim", "device": "", "pixel_format": "gray", "width": 720,
                         "height": 576, "fps": 25, "field_order": "bottom-first", "options": {"edge_samples": "1"}})
            # Not checked against duration x rate: the sim renders live (no pre-render cache
            # here, to keep CI cheap) and is slower than real time on a shared 2-core machine.
            expect["sim0"] = {"frames": None}
            print("  NOTE sim0: frame count not checked against the rate (live rendering is slower than real time)")
        else:
            print("  SKIP sim camera: this build has no sim backend")
        rc, folder = run_take(tmp, cams, seconds)
        check(rc == 0, "swimcap-client exits 0")
        if rc == 0:
            check_take(folder, expect)
            rc2, _ = run_take(tmp, cams, 1)
            check(rc2 == 2, "a second take with the same name is refused (exit %d)" % rc2)
    finally:
        shutil.rmtree(tmp)


def test_kill9():
    print("== kill -9 mid-take")
    tmp = tempfile.mkdtemp(prefix="swimcap_e2e_kill_")
    try:
        cams = [{"name": "cam0", "backend": "testpattern", "device": "0", "pixel_format": "yuv420p", "width": 720,
                 "height": 576, "fps": 25, "field_order": "bottom-first"},
                {"name": "dv0", "backend": "testpattern", "device": "1", "pixel_format": "dv", "width": 720,
                 "height": 576, "fps": 25, "field_order": "bottom-first"}]
        cfg = write_config(tmp, cams)
        p = subprocess.Popen([CLIENT, "record", "--config", cfg, "--take", "crash", "--seconds", "20"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        # Kill once a few commits are on disk (polled, bounded: a slow shared machine only
        # makes this wait longer), half-way into a commit interval.
        csv_path = os.path.join(tmp, "takes", "crash", "node1", "cam0.frames.csv")
        deadline = time.time() + 15
        while time.time() < deadline:
            if os.path.exists(csv_path) and len(read_csv(csv_path)[0]) >= 40:
                break
            time.sleep(0.1)
        time.sleep(0.5)
        os.kill(p.pid, signal.SIGKILL)
        p.wait(timeout=10)
        check(p.returncode == -signal.SIGKILL, "recorder killed with SIGKILL")
        folder = os.path.join(tmp, "takes", "crash", "node1")
        manifest = json.load(open(os.path.join(folder, "manifest.json")))
        check(manifest["state"] == "recording", "the start manifest is intact JSON (state recording)")
        for cam in manifest["cameras"]:
            name = cam["name"]
            rows, partial = read_csv(os.path.join(folder, cam["frames_csv"]))
            in_media = [r for r in rows if r["status"] in ("written", "damaged")]
            probe = ffprobe_frames(os.path.join(folder, cam["files"][0]))
            check(probe is not None, "%s: ffprobe opens the killed recording" % name)
            if not probe:
                continue
            n = probe[1]
            # frames.csv lines are committed after the media data: csv <= media <= csv + one interval.
            check(len(in_media) >= 25, "%s: %d frames committed before the kill" % (name, len(in_media)))
            check(len(in_media) <= n <= len(in_media) + 40,
                  "%s: frames.csv (%d) agrees with the media (%d): at most the last uncommitted second lost" %
                  (name, len(in_media), n))
            if cam["container"] == "matroska":
                worst = max(abs(pt - int(r["session_ns"]) / 1e9) for pt, r in zip(probe[2], in_media))
                check(worst <= 0.0011, "%s: PTS of every committed frame matches frames.csv" % name)
    finally:
        shutil.rmtree(tmp)


def test_aravis(have):
    print("== record from arv-fake-gv-camera-0.8 (GigE Vision on 127.0.0.1)")
    fake = shutil.which("arv-fake-gv-camera-0.8")
    if "aravis" not in have or not fake:
        print("  SKIP: %s" % ("no aravis backend in this build" if "aravis" not in have else "arv-fake-gv-camera-0.8 not installed"))
        return
    serial = "E2E%d" % (os.getpid() % 100000)
    tmp = tempfile.mkdtemp(prefix="swimcap_e2e_gv_")
    log = open(os.path.join(tmp, "fake.log"), "w")
    p = subprocess.Popen([fake, "-i", "127.0.0.1", "-s", serial], stdout=log, stderr=log)
    try:
        cfg = write_config(tmp, [{"name": "x", "backend": "testpattern"}])
        deadline = time.time() + 10
        found = False
        while time.time() < deadline and not found:
            out = subprocess.run([CLIENT, "record", "--config", cfg, "--list"], capture_output=True, text=True, timeout=30).stdout
            found = serial in out
            if not found:
                time.sleep(0.3)
        check(found, "fake camera %s discovered through --list" % serial)
        if not found:
            return
        cams = [{"name": "gv0", "backend": "aravis", "device": serial, "pixel_format": "gray", "width": 512,
                 "height": 512, "fps": 25,
                 "options": {"packet_size": "1400", "packet_socket": "off", "socket_buffer_bytes": "4194304"}}]
        # A fake camera under load can miss a register read while opening; the client reports it
        # as 'unavailable' and a node retries. Do the same, up to 4 attempts, each a new take.
        for attempt in range(1, 5):
            rc, folder, err = run_take(tmp, cams, 3, take="g%d" % attempt, want_stderr=True)
            if rc == 0 or "unavailable:" not in err:
                break
            print("    attempt %d: camera unavailable, retrying" % attempt)
            time.sleep(1)
        check(rc == 0, "swimcap-client exits 0 recording the GigE camera")
        if rc == 0:
            # The fake camera emits frames from a software timer in its own process: under
            # load it can emit a few less than 3 s x 25 fps (seen: 73), each one numbered. What
            # must hold exactly is that every frame it numbered is accounted for (checked in
            # check_take); the count against the rate only within 10 %.
            check_take(folder, {"gv0": {"min_frames": 68}})
    finally:
        p.kill()
        p.wait()
        log.close()
        shutil.rmtree(tmp)


def main():
    have, listing = backends()
    print("backends in this build:", ", ".join(sorted(have)))
    check("testpattern" in have, "--list shows the testpattern backend")
    test_testpattern_and_sim(have)
    test_kill9()
    test_aravis(have)
    if FAILURES:
        print("%d check(s) FAILED:\n  %s" % (len(FAILURES), "\n  ".join(FAILURES)))
        return 1
    print("all checks passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())

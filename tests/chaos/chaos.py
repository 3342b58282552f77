#!/usr/bin/env python3
"""swimcap fault matrix: scripted faults injected into a live 3-node session.

Each scenario starts one swimcap-server and three capture nodes (two timing sim cameras
each) in network namespaces (tests/chaos/lab.py), starts a take, injects its fault
mid-take, stops the take, and then reconciles every camera of every node against its
media file (ffprobe -count_frames) and the sim ground truth (tests/chaos/reconcile.py):
every captured frame must be written, dropped with a recorded reason, or lost with a
recorded reason, and every media file must open.

  chaos.py --build DIR [--mode short|long] [--only a,b] [--json OUT] [--markdown OUT] [--keep]

  short  (ctest chaos/short, inside `make check`): one run of each scenario, short takes.
  long   (`make chaos`): 20 client kills, link down 5 s and 60 s, longer takes.

Scenarios a fault in the product makes fail on purpose are listed in EXPECTED_FAILURES
with the reason; they print XFAIL (and XPASS once fixed) instead of hiding the fault.
Exit: 0 all passed (or expected failures), 1 a check failed, 77 skipped (needs root for
namespaces, mounts and cgroups).
"""
import argparse
import json
import os
import random
import shutil
import sys
import time
import traceback

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import lab as labmod  # noqa: E402
from lab import Lab, LabError, now_ns  # noqa: E402
from reconcile import (account_camera, account_sequence_camera, clock_step_windows, ffprobe_count,  # noqa: E402
                       take_parts)

NODE_SPECS = [  # id, cameras (pool6 camera, phase ms), injected clock offset ms, drift ppm
    ("n1", [("lat-1", 0), ("lat-2", 13.7)], -37.0, 40.0),
    ("n2", [("lat-3", 7.1), ("lat-4", 31.3)], 12.0, -80.0),
    ("n3", [("bottom-1", 19.9), ("bottom-2", 3.3)], 250.0, 65.0),
]

# scenario -> check name -> why it is expected to fail today (product bug, reported).
# Empty: the last entry (a node cut off from the clock sync stated its last fit's
# uncertainty, n2 5.1 ms off at +-0.21 ms) is fixed by ClockMapping::UncertaintyAt.
LINK_TS_CHECK = "n2's kept frames' session time within max(2 ms, stated uncertainty) of the truth"
EXPECTED_FAILURES = {}

OPEN_LABS = []


class Scenario:
    def __init__(self, name, description):
        self.name, self.description = name, description
        self.runs = 0
        self.accounts = []
        self.checks = []  # (name, ok, detail)
        self.notes = []
        self.error = None
        self.seconds = 0.0

    def check(self, name, ok, detail=""):
        self.checks.append((name, bool(ok), detail))
        xf = EXPECTED_FAILURES.get(self.name, {}).get(name)
        tag = ("ok   " if ok else "FAIL ") if not xf else ("XPASS" if ok else "XFAIL")
        print("    %s %s%s" % (tag, name, (": " + detail) if detail else ""))
        return ok

    def failed_checks(self):
        xf = EXPECTED_FAILURES.get(self.name, {})
        return [c for c in self.checks if not c[1] and c[0] not in xf]

    def xfailed(self):
        xf = EXPECTED_FAILURES.get(self.name, {})
        return [(c[0], xf[c[0]]) for c in self.checks if not c[1] and c[0] in xf]

    def totals(self):
        t = {"captured": 0, "written": 0, "damaged": 0, "dropped": {}, "lost": {}, "unexplained": 0,
             "files_total": 0, "files_valid": 0, "wrong_side": 0, "edge": 0, "ts_error_max_us": 0.0,
             "time_flagged": 0, "flagged_error_max_us": 0.0}
        for a in self.accounts:
            t["captured"] += a.captured
            t["written"] += a.written
            t["damaged"] += a.damaged
            t["unexplained"] += a.unexplained
            t["files_total"] += a.files_total
            t["files_valid"] += a.files_valid
            t["wrong_side"] += a.wrong_side
            t["edge"] += a.edge
            for k, v in a.dropped.items():
                t["dropped"][k] = t["dropped"].get(k, 0) + v
            for k, v in a.lost.items():
                t["lost"][k] = t["lost"].get(k, 0) + v
            if a.ts_errors:
                t["ts_error_max_us"] = max(t["ts_error_max_us"], max(abs(e) for e in a.ts_errors) / 1000)
            t["time_flagged"] += a.time_flagged
            if a.flagged_errors:
                t["flagged_error_max_us"] = max(t["flagged_error_max_us"],
                                                max(abs(e) for e in a.flagged_errors) / 1000)
        return t


# ---- session helpers ----------------------------------------------------------------------------

def new_lab(args, orphan_timeout_ms=60000, specs=NODE_SPECS, console=False):
    lab = Lab(args.build, tag="chaos", orphan_timeout_ms=orphan_timeout_ms, keep=args.keep, console=console)
    OPEN_LABS.append(lab)
    lab.setup_network()
    for node_id, cams, off, drift in specs:
        lab.add_node(node_id, cams, off, drift)
    return lab


def close_lab(lab):
    if lab in OPEN_LABS:
        OPEN_LABS.remove(lab)
    lab.close()


def start_session(lab, settle_s):
    lab.start_server()
    for n in lab.nodes:
        n.start()
    lab.wait_synced(len(lab.nodes))
    time.sleep(settle_s)  # clock-sync samples for a drift fit before the first take


def wait_node_synced(lab, node_id, timeout=30):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        st = lab.ctl_json("status", check=False)
        if st:
            for x in st.get("nodes", []):
                if x.get("node") == node_id and x.get("connected") and x.get("clock_synced"):
                    return True
        time.sleep(0.2)
    return False


def session_json(take_dir):
    p = os.path.join(take_dir, "session.json")
    try:
        return json.load(open(p))
    except (OSError, ValueError):
        return None


def server_manifest(stop_reply):
    if not stop_reply or not stop_reply.get("manifest"):
        return None
    try:
        return json.load(open(stop_reply["manifest"]))
    except (OSError, ValueError):
        return None


def account_take(sc, lab, folder, t0_ns, t1_ns, kills=None, extra_texts=None):
    """Reconciles every camera of every node incarnation that took part in one take.

    kills: {node id: (incarnation index, kill instant)} for nodes SIGKILLed during it.
    """
    kills = kills or {}
    for n in lab.nodes:
        d = lab.take_dir(n, folder)
        if not os.path.isdir(d):
            sc.check("%s has a take folder" % n.id, False, d)
            continue
        node_dir = os.path.join(d, n.id)
        # A node process restarted mid-take records the rest of it in <node>/part2, part3, ...:
        # the j-th incarnation that took part in the take owns the j-th part.
        parts = take_parts(node_dir)
        joined = 0
        for k, inc in enumerate(n.incarnations):
            if inc["started_ns"] > (t1_ns or now_ns()):
                continue  # started after the take
            if k in [kk for kk, _ in [kills.get(n.id, (None, None))]]:
                kill_ns = kills[n.id][1]
            else:
                kill_ns = None
            if k < len(n.incarnations) - 1 and kill_ns is None and inc["proc"].killed_at_ns is None:
                continue  # an earlier incarnation that ended before this take
            if kill_ns is None and inc["proc"].killed_at_ns is not None and inc["proc"].killed_at_ns < t0_ns:
                continue
            if k > 0 and not any(os.path.exists(os.path.join(inc["truth_dir"], "%s.truth.csv" % cam))
                                 for cam, _ in n.cameras):
                continue  # its cameras never streamed in this take
            d = parts[joined] if joined < len(parts) else os.path.join(node_dir, "part%d" % (joined + 1))
            joined += 1
            if not os.path.isdir(d):
                sc.check("%s#%d recorded its part of the take" % (n.id, k), False, "%s missing" % d)
                continue
            info = session_json(d)
            w0 = t0_ns
            w1 = t1_ns
            if info and kill_ns is None:
                w0 = info.get("t0_ns") or t0_ns
                w1 = info.get("t1_ns") or t1_ns
            texts = [n.log_text(), json.dumps(info or {})] + list(extra_texts or [])
            for cam, _ in n.cameras:
                if k > 0 and not os.path.exists(os.path.join(inc["truth_dir"], "%s.truth.csv" % cam)):
                    continue
                acc = account_camera(n.id, cam, k, d, inc["truth_dir"], (w0, w1), kill_ns=kill_ns,
                                     extra_reason_texts=texts, doubt_windows=clock_step_windows(info))
                sc.accounts.append(acc)
                for note in acc.notes:
                    print("      %s/%s#%d: %s" % (n.id, cam, k, note))


def common_checks(sc):
    t = sc.totals()
    sc.check("every captured frame written, dropped or lost with a reason", t["unexplained"] == 0,
             "%d unexplained of %d captured" % (t["unexplained"], t["captured"]))
    sc.check("every media file opens (ffprobe)", t["files_total"] > 0 and t["files_valid"] == t["files_total"],
             "%d/%d" % (t["files_valid"], t["files_total"]))
    sc.check("no frame kept outside [T0, T1)", t["wrong_side"] == 0, "%d" % t["wrong_side"])
    return t


def kept_after(sc, node_id, since_ns, lab, folder):
    """Frames of node_id kept with session time >= since_ns (from frames.csv)."""
    n = lab.node(node_id)
    total = 0
    for d in take_parts(os.path.join(lab.take_dir(n, folder), node_id)):
        for cam, _ in n.cameras:
            p = os.path.join(d, "%s.frames.csv" % cam)
            if not os.path.exists(p):
                continue
            for line in open(p).read().splitlines()[1:]:
                f = line.split(",")
                if len(f) >= 8 and f[1] == "written" and f[7] and int(f[7]) >= since_ns:
                    total += 1
    return total


# ---- scenarios --------------------------------------------------------------------------------------

def sc_kill_client(args, rng):
    sc = Scenario("kill -9 client", "a random node SIGKILLed at a random point of the take, restarted 1 s later "
                  "(as systemd would)")
    runs = 20 if args.mode == "long" else 1
    take_s = 6.0 if args.mode == "long" else 4.0
    lab = new_lab(args, orphan_timeout_ms=3000)
    try:
        start_session(lab, 2.0)
        for r in range(runs):
            victim = rng.choice(lab.nodes)
            at = rng.uniform(0.1, take_s - 0.3)
            print("  run %d: kill -9 %s %.2f s after start" % (r + 1, victim.id, at))
            out, folder = lab.start_take("kill%02d" % r)
            t0 = out["t0_ns"]
            time.sleep(at)
            k = len(victim.incarnations) - 1
            kill_ns = victim.proc.kill9()
            time.sleep(1.0)
            victim.start()
            time.sleep(max(0.5, take_s - at - 1.0))
            rejoin_from = now_ns()
            time.sleep(1.5)
            stop = lab.stop_take()
            sm = server_manifest(stop)
            t1 = sm["take"]["t1_ns"] if sm else now_ns()
            time.sleep(1.0)
            account_take(sc, lab, folder, t0, t1, kills={victim.id: (k, kill_ns)})
            sc.check("run %d: stop answered with a session manifest" % (r + 1), sm is not None)
            if kill_ns > t0 + 200_000_000:
                sc.check("run %d: restarted %s rejoined the take and kept frames" % (r + 1, victim.id),
                         kept_after(sc, victim.id, rejoin_from, lab, folder) > 0,
                         "frames kept by %s after its restart" % victim.id)
            if not wait_node_synced(lab, victim.id):
                sc.check("run %d: %s back in the session" % (r + 1, victim.id), False)
            sc.runs += 1
        common_checks(sc)
    finally:
        close_lab(lab)
    return sc


def sc_kill_server(args, rng):
    sc = Scenario("kill -9 server", "the server SIGKILLed mid-take and restarted 1 s later; nodes keep "
                  "recording; the operator stops the take on the restarted server")
    take_s = 6.0 if args.mode == "long" else 4.0
    lab = new_lab(args, orphan_timeout_ms=60000)
    try:
        start_session(lab, 2.0)
        out, folder = lab.start_take("srvkill")
        t0 = out["t0_ns"]
        at = rng.uniform(0.5, take_s / 2)
        time.sleep(at)
        killed = lab.server.kill9()
        time.sleep(1.0)
        lab.start_server()
        lab.wait_synced(len(lab.nodes))
        time.sleep(max(0.5, take_s - at - 1.0))
        before_stop = now_ns()
        stop = lab.stop_take()
        time.sleep(2.0)
        sc.check("nodes kept recording through the server restart",
                 all(kept_after(sc, n.id, killed + 500_000_000, lab, folder) > 0 for n in lab.nodes))
        sc.check("stop on the restarted server is accepted", stop is not None,
                 "" if stop else lab.ctl("stop", check=False).stdout.strip()[:200])
        # Wait (bounded) for the nodes to finish the take; they must not record forever.
        deadline = time.monotonic() + 8
        finished = False
        while time.monotonic() < deadline:
            if all(session_json(os.path.join(lab.take_dir(n, folder), n.id)) for n in lab.nodes):
                finished = True
                break
            time.sleep(0.5)
        sc.check("every node finished the take after the operator's stop", finished,
                 "session.json written by %d/3 nodes" % sum(
                     1 for n in lab.nodes if session_json(os.path.join(lab.take_dir(n, folder), n.id))))
        t1 = None
        infos = [session_json(os.path.join(lab.take_dir(n, folder), n.id)) for n in lab.nodes]
        if all(infos):
            t1 = max(i["t1_ns"] for i in infos)
        else:
            t1 = before_stop
        account_take(sc, lab, folder, t0, t1)
        sc.runs = 1
        common_checks(sc)
    finally:
        close_lab(lab)
    return sc


def sc_link_down(args, rng, seconds):
    sc = Scenario("link down %d s" % seconds, "n2's link cut for %d s mid-take (ip link down); it keeps "
                  "recording, reconnects and gets the stop" % seconds)
    before = 1.5
    lab = new_lab(args, orphan_timeout_ms=(seconds + 30) * 1000)
    try:
        start_session(lab, 2.0)
        out, folder = lab.start_take("link%d" % seconds)
        t0 = out["t0_ns"]
        time.sleep(before)
        victim = lab.node("n2")
        victim.link(False)
        down_at = now_ns()
        time.sleep(seconds)
        victim.link(True)
        up_at = now_ns()
        ok = wait_node_synced(lab, "n2", timeout=20)
        sc.check("n2 reconnected after the link came back", ok)
        time.sleep(1.0)
        stop = lab.stop_take()
        sm = server_manifest(stop)
        t1 = sm["take"]["t1_ns"] if sm else now_ns()
        time.sleep(1.5)
        sc.check("n2 kept recording while its link was down",
                 kept_after(sc, "n2", down_at + 1_000_000_000, lab, folder) > seconds * 25 * 2 * 0.5)
        info = session_json(os.path.join(lab.take_dir(victim, folder), "n2"))
        sc.check("n2 stopped at the operator's T1, not by itself",
                 bool(info) and info.get("stop_reason") == "stop", (info or {}).get("stop_reason", "no session.json"))
        if sm:
            node = sm.get("nodes", {}).get("n2", {})
            sc.check("server manifest has n2's stop ack", node.get("missing_acks") == [],
                     "missing %s" % node.get("missing_acks"))
        first = len(sc.accounts)
        account_take(sc, lab, folder, t0, t1)
        if args.mode == "long":
            mine = [a for a in sc.accounts[first:] if a.node == "n2"]
            err_us = max((abs(e) for a in mine for e in a.ts_errors), default=0) / 1000
            bound_us = max(2000.0, max((a.max_uncertainty_ns for a in mine), default=0) / 1000)
            sc.check(LINK_TS_CHECK, err_us <= bound_us, "max |error| %.0f us, bound %.0f us" % (err_us, bound_us))
        sc.notes.append("link down %.1f s, n2 back in the session %.1f s after the link came up"
                        % ((up_at - down_at) / 1e9, (now_ns() - up_at) / 1e9))
        sc.runs = 1
        common_checks(sc)
    finally:
        close_lab(lab)
    return sc


def sc_disk_full(args, rng):
    sc = Scenario("disk full", "n2's output is a 96 MiB tmpfs, filled to the last byte mid-take")
    lab = new_lab(args)
    try:
        victim = lab.node("n2")
        lab.mount_tmpfs(victim.output_root, 96)
        start_session(lab, 2.0)
        out, folder = lab.start_take("diskfull")
        t0 = out["t0_ns"]
        time.sleep(1.5)
        filler = os.path.join(victim.output_root, "filler.bin")
        with open(filler, "wb") as f:
            try:
                while True:
                    f.write(b"\0" * (1 << 20))
                    f.flush()
            except OSError:
                pass
        full_at = now_ns()
        st = os.statvfs(victim.output_root)
        sc.notes.append("free after filling: %d KiB" % (st.f_bavail * st.f_frsize // 1024))
        time.sleep(2.5)
        stop = lab.stop_take()
        sm = server_manifest(stop)
        t1 = sm["take"]["t1_ns"] if sm else now_ns()
        time.sleep(1.0)
        texts = [json.dumps(sm or {})]
        account_take(sc, lab, folder, t0, t1, extra_texts=texts)
        others_ok = all(kept_after(sc, n.id, full_at + 500_000_000, lab, folder) > 0 for n in lab.nodes if n.id != "n2")
        sc.check("the other nodes kept recording", others_ok)
        ack = ((sm or {}).get("nodes", {}).get("n2", {}))
        sc.check("the server learned why n2 stopped (stop ack or manifest)",
                 "space" in json.dumps(ack).lower() or "space" in victim.log_text().lower(),
                 json.dumps(ack.get("acks", ack))[:200])
        sc.runs = 1
        common_checks(sc)
        os.remove(filler)
    finally:
        close_lab(lab)
    return sc


def sc_slow_disk(args, rng):
    sc = Scenario("slow disk", "n3 writes to ext4 on a loop device; mid-take its writes are throttled to "
                  "16 KiB/s for 4 s (blkio cgroup), so its writers stall and the bounded queue drops")
    lab = new_lab(args)
    try:
        victim = lab.node("n3")
        mm = lab.mount_loop_ext4(victim.output_root, 128)
        cg = lab.blkio_cgroup("slow")
        start_session(lab, 2.0)
        out, folder = lab.start_take("slowdisk")
        t0 = out["t0_ns"]
        time.sleep(1.0)
        # Every thread of the node (only its writers touch that disk).
        tasks = os.listdir("/proc/%d/task" % node_pid(victim))
        with open(os.path.join(cg, "blkio.throttle.write_bps_device"), "w") as f:
            f.write("%s %d\n" % (mm, 16 * 1024))
        for tid in tasks:
            try:
                with open(os.path.join(cg, "tasks"), "w") as f:
                    f.write(tid)
            except OSError:
                pass
        time.sleep(4.0)
        with open(os.path.join(cg, "blkio.throttle.write_bps_device"), "w") as f:
            f.write("%s 0\n" % mm)
        # Back to the root cgroup so the cgroup can be removed at the end.
        for tid in tasks:
            try:
                with open("/sys/fs/cgroup/blkio/tasks", "w") as f:
                    f.write(tid)
            except OSError:
                pass
        time.sleep(2.5)
        stop = lab.stop_take()
        sm = server_manifest(stop)
        t1 = sm["take"]["t1_ns"] if sm else now_ns()
        time.sleep(1.5)
        account_take(sc, lab, folder, t0, t1)
        t = sc.totals()
        q = t["dropped"].get("dropped-queue-full", 0)
        sc.check("the stalled writers dropped frames at the bounded queue, each with a line", q > 0, "%d" % q)
        man = json.load(open(os.path.join(lab.take_dir(victim, folder), "n3", "manifest.json")))
        mq = sum(c["drops"]["queue_full"] for c in man["cameras"])
        sc.check("manifest queue_full counts match the frames.csv lines", mq == q, "manifest %d, lines %d" % (mq, q))
        sc.check("n3 recovered after the disk came back (frames written after)",
                 kept_after(sc, "n3", t1 - 1_500_000_000, lab, folder) > 0)
        sc.runs = 1
        common_checks(sc)
    finally:
        close_lab(lab)
    return sc


def node_pid(node):
    """The swimcap-client-session process itself (ip netns exec execs it, same PID)."""
    return node.proc.pid


def node_offset_ns(lab, node_id):
    st = lab.ctl_json("status", check=False) or {}
    for x in st.get("nodes", []):
        if x.get("node") == node_id and x.get("clock_synced"):
            return x.get("clock_offset_ns")
    return None


def wait_log(node, text, since, timeout):
    """True once `text` appears in the node's log after character `since`."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if text in node.log_text()[since:]:
            return True
        time.sleep(0.1)
    return False


def clock_step_take(sc, lab, i, step, take_s):
    """One take during which the running n2's clock is stepped by `step` ms (test hook)."""
    victim = lab.node("n2")
    out, folder = lab.start_take("clock%d" % i)
    t0 = out["t0_ns"]
    time.sleep(take_s / 3)
    before = node_offset_ns(lab, "n2")
    log_at = len(victim.log_text())
    at = victim.step_clock(step)
    sc.check("take %d: running n2 took the clock step of %+d ms (clock_step_file hook)" % (i, step), at is not None)
    detected = wait_log(victim, "clock step detected", log_at, 6.0)
    sc.check("take %d: n2's clock sync detected the step and said so (node log)" % i, detected)
    time.sleep(1.5)  # a status report with the refitted offset
    after = node_offset_ns(lab, "n2")
    if before is not None and after is not None:
        # offset = session - node clock: a node clock stepped by +step moves it by -step.
        moved_ms = (after - before) / 1e6
        sc.check("take %d: n2's clock-sync offset followed the step (%+.0f ms)" % (i, -step),
                 abs(moved_ms + step) < 2.0, "moved %+.3f ms" % moved_ms)
    resynced_from = now_ns()
    time.sleep(take_s / 3)
    stop = lab.stop_take()
    sm = server_manifest(stop)
    t1 = sm["take"]["t1_ns"] if sm else now_ns()
    time.sleep(1.0)
    first = len(sc.accounts)
    account_take(sc, lab, folder, t0, t1)
    mine = [a for a in sc.accounts[first:] if a.node == "n2"]
    node_dir = os.path.join(lab.take_dir(victim, folder), "n2")
    info = session_json(node_dir) or {}
    seen = info.get("clock_steps") or []
    jumps = ", ".join("%+.3f ms" % (x.get("jump_ns", 0) / 1e6) for x in seen)
    sc.check("take %d: n2's session.json names one clock step of %+.0f ms (offset jump)" % (i, -step),
             len(seen) == 1 and abs(seen[0].get("jump_ns", 0) / 1e6 + step) < 20.0, jumps or "none")
    sc.check("take %d: n2 recorded through the step in one process (one part) and after it" % i,
             len(take_parts(node_dir)) == 1 and kept_after(sc, "n2", resynced_from, lab, folder) > 0)
    lost = {}
    for a in mine:
        for k, v in a.lost.items():
            lost[k] = lost.get(k, 0) + v
    sc.check("take %d: n2 lost no frame across its clock step" % i,
             not lost and sum(a.unexplained for a in mine) == 0, fmt_reasons(lost))
    flagged = sum(a.time_flagged for a in mine)
    worst = max((abs(e) for a in mine for e in a.flagged_errors), default=0) / 1e6
    sc.check("take %d: n2 flagged the frames around the step (host time in its stated doubt window)" % i,
             flagged > 0, "%d frames flagged, their max |error| %.1f ms" % (flagged, worst))
    sc.notes.append("take %d: n2 stepped %+d ms while recording: detected (%s), %d frames flagged (max |error| "
                    "%.1f ms), %d kept" % (i, step, jumps or "not detected", flagged, worst,
                                           sum(a.written for a in mine)))
    sc.runs += 1


def clock_restart_take(sc, lab, i, step, take_s):
    """One take during which n2 is restarted (kill -9) with its clock stepped by `step` ms."""
    out, folder = lab.start_take("clock%d" % i)
    t0 = out["t0_ns"]
    time.sleep(take_s / 3)
    victim = lab.node("n2")
    k = len(victim.incarnations) - 1
    before = node_offset_ns(lab, "n2")
    kill_ns = victim.proc.kill9()
    victim.start(offset_ms=victim.offset_ms + step)
    ok = wait_node_synced(lab, "n2", timeout=20)
    time.sleep(1.0)
    after = node_offset_ns(lab, "n2")
    if before is not None and after is not None:
        # The restarted process's drift term starts from its own start: the drift accumulated
        # by the old one (-80 ppm x its lifetime) goes with it.
        lived_ms = (victim.incarnations[-1]["started_ns"] - victim.incarnations[k]["started_ns"]) / 1e6
        expected_ms = -step + victim.drift_ppm * 1e-6 * lived_ms
        moved_ms = (after - before) / 1e6
        sc.check("take %d: restarted n2's clock-sync offset followed the step (%+.0f ms, %+.3f ms of drift "
                 "reset)" % (i, -step, expected_ms + step), abs(moved_ms - expected_ms) < 2.0,
                 "moved %+.3f ms" % moved_ms)
    rejoin_from = now_ns()
    time.sleep(take_s / 3)
    stop = lab.stop_take()
    sm = server_manifest(stop)
    t1 = sm["take"]["t1_ns"] if sm else now_ns()
    time.sleep(1.0)
    sc.check("take %d: n2 back after its restart with the clock stepped %+.0f ms" % (i, step), ok)
    account_take(sc, lab, folder, t0, t1, kills={"n2": (k, kill_ns)})
    sc.check("take %d: restarted n2 kept frames after its clock step" % i,
             kept_after(sc, "n2", rejoin_from, lab, folder) > 0)
    sc.runs += 1


def sc_clock(args, rng):
    specs = [(NODE_SPECS[0][0], NODE_SPECS[0][1], -37.0, 200.0), NODE_SPECS[1],
             (NODE_SPECS[2][0], NODE_SPECS[2][1], 250.0, -200.0)]
    take_s = 20.0 if args.mode == "long" else 5.0
    sc = Scenario("clock step/drift", "n1 drifts +200 ppm and n3 -200 ppm all along; mid-take the running n2's "
                  "clock is stepped +1 s (long mode: then -1 s in a second take, and a third take restarts n2 "
                  "with its clock stepped +1 s)")
    lab = new_lab(args, specs=specs, orphan_timeout_ms=5000)
    try:
        start_session(lab, 3.0)
        steps = [1000, -1000] if args.mode == "long" else [1000]
        for i, step in enumerate(steps):
            clock_step_take(sc, lab, i, step, take_s)
        if args.mode == "long":
            clock_restart_take(sc, lab, len(steps), 1000, take_s)
        t = common_checks(sc)
        # The promise: within the node's stated uncertainty; 2 ms is the floor on a loaded box.
        # Frames the node flagged (host time inside a clock step's doubt window) are apart.
        bound_us = max(2000.0, max((a.max_uncertainty_ns for a in sc.accounts), default=0) / 1000)
        sc.check("kept frames' session time within max(2 ms, stated uncertainty) of the truth, unless flagged "
                 "(drift 200 ppm, step 1 s)", t["ts_error_max_us"] <= bound_us,
                 "max |error| %.0f us, bound %.0f us; %d flagged" % (t["ts_error_max_us"], bound_us, t["time_flagged"]))
        sc.check("flagged frames off by at most the step (1 s) + that bound",
                 t["flagged_error_max_us"] <= 1_000_000 + bound_us, "max |error| %.0f us" % t["flagged_error_max_us"])
    finally:
        close_lab(lab)
    return sc


def sc_camera_loss(args, rng):
    sc = Scenario("GigE camera loss", "n3 also records arv-fake-gv-camera-0.8 (GigE Vision, its own loopback) "
                  "dropping 5 packets per thousand; the camera is SIGKILLed mid-take and restarted; a second "
                  "take checks the camera is back")
    fake = shutil.which("arv-fake-gv-camera-0.8")
    if not fake:
        sc.check("arv-fake-gv-camera-0.8 installed (aravis-tools)", False)
        return sc
    lab = new_lab(args)
    try:
        victim = lab.node("n3")
        serial = "CHAOS%d" % (os.getpid() % 100000)
        victim.extra_cameras = [{"name": "gige", "backend": "aravis", "device": serial, "pixel_format": "gray",
                                 "width": 256, "height": 256, "fps": 25,
                                 "options": {"packet_size": 1400, "packet_socket": "off",
                                             "socket_buffer_bytes": 4194304}}]
        cam_proc = lab.spawn("fakegv.0", victim.ns, [fake, "-i", "127.0.0.1", "-s", serial, "-r", "5"])
        time.sleep(1.0)
        start_session(lab, 2.0)
        out, folder = lab.start_take("gige1")
        t0 = out["t0_ns"]
        time.sleep(1.5)
        lost_at = cam_proc.kill9()
        time.sleep(1.0)
        cam_proc = lab.spawn("fakegv.1", victim.ns, [fake, "-i", "127.0.0.1", "-s", serial, "-r", "5"])
        time.sleep(2.0)
        stop = lab.stop_take()
        sm = server_manifest(stop)
        t1 = sm["take"]["t1_ns"] if sm else now_ns()
        time.sleep(1.0)
        account_take(sc, lab, folder, t0, t1)
        d = os.path.join(lab.take_dir(victim, folder), "n3")
        gv = account_sequence_camera("n3", "gige", d, [victim.log_text(), json.dumps(sm or {})])
        sc.accounts.append(gv)
        for note in gv.notes:
            print("      n3/gige: %s" % note)
        kept_before = sum(1 for line in open(os.path.join(d, "gige.frames.csv")).read().splitlines()[1:]
                          if line.split(",")[1] in ("written", "damaged"))
        sc.check("GigE frames written before the camera was killed", kept_before > 10, "%d" % kept_before)
        sc.check("the camera loss is recorded with its reason", gv.camera_stop_reason == "camera disconnected",
                 str(gv.camera_stop_reason))
        sc.check("the sim cameras of n3 kept recording after the GigE camera was lost",
                 kept_after(sc, "n3", lost_at + 1_000_000_000, lab, folder) > 0)
        # The camera is back: the next take must record it again.
        out2, folder2 = lab.start_take("gige2")
        time.sleep(2.5)
        stop2 = lab.stop_take()
        time.sleep(1.0)
        d2 = os.path.join(lab.take_dir(victim, folder2), "n3")
        p2 = os.path.join(d2, "gige.frames.csv")
        again = 0
        if os.path.exists(p2):
            again = sum(1 for line in open(p2).read().splitlines()[1:] if line.split(",")[1] == "written")
        sc.check("after the camera came back, the next take records it again", again > 10,
                 "%d GigE frames written in take 2" % again)
        st = lab.ctl_json("status", check=False) or {}
        n3 = next((x for x in st.get("nodes", []) if x.get("node") == "n3"), {})
        gcam = next((c for c in n3.get("cameras", []) if c.get("camera") == "gige"), {})
        sc.check("the server's status shows the GigE camera reopened by n3 (state ok, reopens >= 1)",
                 gcam.get("state") == "ok" and gcam.get("reopens", 0) >= 1,
                 "state %r, reopens %r" % (gcam.get("state"), gcam.get("reopens")))
        # Whatever happened to take 2 on n3, what it left on disk must open.
        if stop2 is not None and os.path.isdir(d2):
            bad = []
            for f in sorted(os.listdir(d2)):
                if f.endswith(".mkv"):
                    ok, n, msg = ffprobe_count(os.path.join(d2, f))
                    if not ok:
                        bad.append("%s (%d bytes)" % (f, os.path.getsize(os.path.join(d2, f))))
            sc.check("the files n3 left for take 2 open (ffprobe)", not bad, "unreadable: " + ", ".join(bad))
        sc.runs = 1
        common_checks(sc)
    finally:
        close_lab(lab)
    return sc


SCENARIOS = {
    "kill-client": sc_kill_client,
    "kill-server": sc_kill_server,
    "link-down": lambda a, r: sc_link_down(a, r, 5),
    "link-down-60": lambda a, r: sc_link_down(a, r, 60),
    "disk-full": sc_disk_full,
    "slow-disk": sc_slow_disk,
    "clock": sc_clock,
    "camera-loss": sc_camera_loss,
}
# camera-loss (about 25 s) is in the short mode since its 1-frame flake was fixed in the
# aravis backend (a buffer whose leader packet was lost came back with the id of the frame it
# held 16 frames earlier: docs/reliability.md, "Product bugs the matrix found").
SHORT = ["kill-client", "kill-server", "link-down", "disk-full", "camera-loss", "clock", "slow-disk"]
LONG = ["kill-client", "kill-server", "link-down", "link-down-60", "disk-full", "camera-loss", "clock", "slow-disk"]


def fmt_reasons(d):
    return ", ".join("%d %s" % (v, k) for k, v in sorted(d.items())) if d else "0"


def table(results, markdown=False):
    head = ["scenario", "runs", "captured", "written", "dropped (reason)", "lost (reason)", "files valid", "result"]
    rows = []
    for sc in results:
        t = sc.totals()
        lost = dict(t["lost"])
        if t["unexplained"]:
            lost["UNEXPLAINED"] = t["unexplained"]
        if sc.error:
            res = "ERROR"
        elif sc.failed_checks():
            res = "FAIL"
        elif sc.xfailed():
            res = "XFAIL"
        else:
            res = "pass"
        written = str(t["written"]) + (" (%d damaged)" % t["damaged"] if t["damaged"] else "")
        rows.append([sc.name, str(sc.runs), str(t["captured"]), written, fmt_reasons(t["dropped"]),
                     fmt_reasons(lost), "%d/%d" % (t["files_valid"], t["files_total"]), res])
    if markdown:
        out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        out += ["| " + " | ".join(r) + " |" for r in rows]
        return "\n".join(out)
    widths = [max(len(h), *(len(r[i]) for r in rows)) if rows else len(h) for i, h in enumerate(head)]
    line = lambda r: "  ".join(c.ljust(widths[i]) for i, c in enumerate(r))  # noqa: E731
    return "\n".join([line(head), line(["-" * w for w in widths])] + [line(r) for r in rows])


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--build", default=os.environ.get("SWIMCAP_BINARY_DIR", "build/release"))
    p.add_argument("--mode", choices=["short", "long"], default="short")
    p.add_argument("--only", help="comma-separated scenario names (%s)" % ", ".join(SCENARIOS))
    p.add_argument("--json", help="write the results here")
    p.add_argument("--markdown", help="write the table as Markdown here")
    p.add_argument("--keep", action="store_true", help="keep the work folders")
    p.add_argument("--seed", type=int, default=None)
    args = p.parse_args()
    seed = args.seed if args.seed is not None else int(time.time())
    rng = random.Random(seed)
    if not labmod.can_use_netns("scch%d" % (os.getpid() % 10000)):
        print("SKIP: tests/chaos needs root (network namespaces, tmpfs/loop mounts, blkio cgroups); run as root (CI does)")
        return labmod.SKIP
    if not shutil.which("ffprobe"):
        print("SKIP: ffprobe (the independent reader) is not installed")
        return labmod.SKIP
    labmod.install_signal_teardown(OPEN_LABS)
    names = args.only.split(",") if args.only else (LONG if args.mode == "long" else SHORT)
    print("== swimcap fault matrix (%s mode, seed %d)" % (args.mode, seed))
    results = []
    started = time.monotonic()
    for name in names:
        if name not in SCENARIOS:
            print("unknown scenario %s" % name)
            return 2
        print("-- %s" % name)
        t = time.monotonic()
        try:
            sc = SCENARIOS[name](args, rng)
        except (LabError, OSError, KeyError, ValueError, TypeError) as e:
            sc = Scenario(name, "")
            sc.error = "%s: %s" % (type(e).__name__, e)
            print("    ERROR %s" % sc.error)
            traceback.print_exc()
            for lab in list(OPEN_LABS):
                close_lab(lab)
        sc.seconds = time.monotonic() - t
        for n in sc.notes:
            print("    note: %s" % n)
        results.append(sc)
    print()
    print(table(results))
    print("(%.0f s; captured = frames the sim cameras produced while their node was recording the take)"
          % (time.monotonic() - started))
    if args.markdown:
        with open(args.markdown, "w") as f:
            f.write(table(results, markdown=True) + "\n")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"mode": args.mode, "seed": seed, "scenarios": [
                {"name": sc.name, "description": sc.description, "runs": sc.runs, "seconds": sc.seconds,
                 "error": sc.error, "totals": sc.totals(), "notes": sc.notes,
                 "checks": [{"name": c[0], "ok": c[1], "detail": c[2]} for c in sc.checks],
                 "expected_failures": dict(sc.xfailed()),
                 "accounts": [a.to_json() for a in sc.accounts]} for sc in results]}, f, indent=2)
    bad = [sc for sc in results if sc.error or sc.failed_checks()]
    for sc in results:
        grouped = {}
        for name, why in sc.xfailed():
            grouped.setdefault(why, []).append(name)
        for why, names in grouped.items():
            more = " (and %d more like it)" % (len(names) - 1) if len(names) > 1 else ""
            print("XFAIL %s: %s%s\n      why: %s" % (sc.name, names[0], more, why))
    if bad:
        print("chaos: %d scenario(s) failed: %s" % (len(bad), ", ".join(sc.name for sc in bad)))
        return 1
    print("chaos: all scenarios passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""swimcap soak: a 3-node session recording take after take for a long time, watching
every daemon for slow leaks.

One swimcap-server and three capture nodes (two rendered sim cameras each) in network
namespaces (tests/chaos/lab.py). Takes of TAKE seconds follow each other with IDLE seconds
between them. Every second the script samples, for the server and each node process,
RSS, open file descriptors and threads (/proc/<pid>/), and from `swimcapctl status` the
cameras' queue depths and drop counters. Every take is reconciled like a chaos scenario
(tests/chaos/reconcile.py: every frame written or dropped with a reason, files open).

Idle value of a daemon after each take: the minimum of RSS, fds and threads sampled every
0.5 s through the idle gap, after the take was reconciled (a thread or descriptor still
closing when the machine is loaded is not counted; a leaked one never goes away).

Long mode (`make soak`, 10 min or more after warm-up): per daemon, a least-squares line
through the idle values over time (the first WARMUP takes left out). It fails when a
slope is positive beyond doubt (its 95 % lower bound > 0) and big enough to matter: RSS
growing more than max(8 MiB, 5 % of its median) per hour, or fds / threads growing by
one or more over the run. End values alone never decide.

Short mode (--short, CTest soak/short in `make check`, about 75 s: TAKES takes of 6 s):
every frame of every take accounted for (0 unexplained, every media file opens), every
daemon alive, no descriptor or thread leak (the smallest idle value of the last third of
the takes above the largest of the first third, which a leak of one per take always
makes and a straggler cannot), and the server's idle RSS at the end within
max(16 MiB, 50 %) of its first idle value. A minute is too short for a memory trend and
the nodes' per-take allocator growth (below) is known: node RSS and every trend are
printed, not judged.

  soak.py --build DIR [--minutes 30] [--take 20] [--idle 4] [--csv OUT] [--keep]
  soak.py --build DIR --short [--takes 6]
  soak.py --self-test     the verdict rules on synthetic series (no root)
  SOAK_MINUTES overrides --minutes (make soak).
Exit 0 pass, 1 fail, 77 skipped (needs root for namespaces).
"""
import argparse
import json
import math
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "chaos"))
import lab as labmod  # noqa: E402
from lab import Lab, now_ns  # noqa: E402
from reconcile import account_camera  # noqa: E402

NODE_SPECS = [("n1", [("lat-1", 0), ("lat-2", 13.7)], -37.0, 40.0),
              ("n2", [("lat-3", 7.1), ("lat-4", 31.3)], 12.0, -80.0),
              ("n3", [("bottom-1", 19.9), ("bottom-2", 3.3)], 250.0, 65.0)]


# Known, reported growth (docs/reliability.md "Soak"): a capture node's RSS rises with the
# number of takes under glibc's default per-thread malloc arenas (flat with
# MALLOC_ARENA_MAX=1: retention by the allocator, not a leak; the writer threads are new
# every take). The other cause measured before, every raw clock-sync exchange kept for the
# life of the process (~3.4 MiB/h), is fixed: ClockSyncClient keeps a ring of the last
# 4096. Up to this slope a node's RSS trend is an expected failure; above it (a new leak),
# a failure.
NODE_RSS_XFAIL_KIB_PER_H = 32 * 1024
NODE_RSS_XFAIL_REASON = ("node RSS grows with takes under glibc's per-thread arenas (flat with MALLOC_ARENA_MAX=1; "
                         "the writer threads are new every take)")


def proc_sample(pid):
    """(rss KiB, fds, threads) of a live process, or None."""
    try:
        rss = threads = None
        for line in open("/proc/%d/status" % pid):
            if line.startswith("VmRSS:"):
                rss = int(line.split()[1])
            elif line.startswith("Threads:"):
                threads = int(line.split()[1])
        fds = len(os.listdir("/proc/%d/fd" % pid))
        return rss, fds, threads
    except (OSError, ValueError):
        return None


def linfit(xs, ys):
    """Least squares y = a + b x: (b, standard error of b)."""
    n = len(xs)
    if n < 3:
        return 0.0, float("inf")
    mx, my = sum(xs) / n, sum(ys) / n
    sxx = sum((x - mx) ** 2 for x in xs)
    if sxx == 0:
        return 0.0, float("inf")
    b = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sxx
    a = my - b * mx
    resid = sum((y - a - b * x) ** 2 for x, y in zip(xs, ys))
    se = math.sqrt(resid / (n - 2) / sxx) if n > 2 else float("inf")
    return b, se


# Student t, 97.5 % quantile, by degrees of freedom (one-sided 95 % lower bound uses t_0.95;
# the two-sided table is the conservative choice).
T975 = {1: 12.71, 2: 4.30, 3: 3.18, 4: 2.78, 5: 2.57, 6: 2.45, 7: 2.36, 8: 2.31, 9: 2.26, 10: 2.23,
        12: 2.18, 15: 2.13, 20: 2.09, 30: 2.04, 60: 2.00}


def t975(df):
    keys = sorted(k for k in T975 if k <= max(df, 1))
    return T975[keys[-1]] if keys else 12.71


TREND_MIN_SECONDS = 600  # shorter runs print their trends but are judged by short_verdict


def short_verdict(name, series):
    """Short mode: fds/threads leak and the server's RSS bound (docstring), from the idle values."""
    out = {"daemon": name, "samples": len(series), "problems": []}
    if len(series) < 3:
        out["problems"].append("only %d idle samples after warm-up (need 3)" % len(series))
        out["ok"] = False
        return out
    third = max(1, len(series) // 3)
    for key, idx in (("fds", 2), ("threads", 3)):
        first, last = [s[idx] for s in series[:third]], [s[idx] for s in series[-third:]]
        out[key + "_idle"] = [s[idx] for s in series]
        if min(last) > max(first):
            out["problems"].append("%s leak: idle %s over the takes (last %d all above the first %d)"
                                   % (key, out[key + "_idle"], third, third))
    rss = [s[1] for s in series]
    out["rss_idle_kib"] = rss
    if name == "server":
        limit = max(16 * 1024, rss[0] // 2)
        out["rss_limit_kib"] = limit
        if rss[-1] - rss[0] > limit:
            out["problems"].append("RSS grew %d KiB in the run (limit %d KiB)" % (rss[-1] - rss[0], limit))
    out["ok"] = not out["problems"]
    return out


def verdict(name, series, judge=True):
    """series: [(t_s, rss_kib, fds, threads)] idle samples after warm-up. judge=False: the
    trend is computed and printed but decides nothing (too short a run)."""
    out = {"daemon": name, "samples": len(series)}
    if len(series) < 4:
        out["ok"] = True
        out["note"] = "too few post-take samples for a trend (%d)" % len(series)
        return out
    ts = [s[0] for s in series]
    problems = []
    for key, idx in (("rss_kib", 1), ("fds", 2), ("threads", 3)):
        ys = [s[idx] for s in series]
        b, se = linfit(ts, ys)
        lo = b - t975(len(ys) - 2) * se
        out[key] = {"first": ys[0], "last": ys[-1], "min": min(ys), "max": max(ys),
                    "slope_per_h": b * 3600, "slope_lo95_per_h": lo * 3600}
        if key == "rss_kib":
            median = sorted(ys)[len(ys) // 2]
            limit = max(8 * 1024, 0.05 * median)  # KiB per hour
            out[key]["limit_per_h"] = limit
            if lo > 0 and b * 3600 > limit:
                what = "RSS grows %.0f KiB/h (95%% lower bound %.0f > 0, limit %.0f)" % (b * 3600, lo * 3600, limit)
                if name.startswith("n") and name != "server" and b * 3600 <= NODE_RSS_XFAIL_KIB_PER_H:
                    out.setdefault("expected", []).append(what)
                else:
                    problems.append(what)
        else:
            growth = b * (ts[-1] - ts[0])
            if lo > 0 and growth >= 1.0:
                problems.append("%s grow %.2f over the run (slope %.2f/h, 95%% lower bound > 0)" % (key, growth, b * 3600))
    if not judge:
        out["judged"] = False
        out["not_judged"] = problems + out.pop("expected", [])
        problems = []
    out["ok"] = not problems
    out["problems"] = problems
    return out


def camera_status(st):
    """{node/camera: (queue_depth, drops total)} from a status reply (keys as the server gives them)."""
    out = {}
    for n in (st or {}).get("nodes", []):
        for c in n.get("cameras", []) or []:
            drops = c.get("drops") or {}
            if not isinstance(drops, dict):
                total = 0
            elif "total" in drops:
                total = drops["total"]
            else:
                total = sum(v for v in drops.values() if isinstance(v, (int, float)))
            out["%s/%s" % (n.get("node"), c.get("camera_id") or c.get("camera") or c.get("id"))] = (
                c.get("queue_depth"), total)
    return out


def self_test():
    """The verdict rules on synthetic idle series (CTest soak/verdict, no root): each must
    catch what it is for and pass what is noise. Returns the number of wrong verdicts."""
    def series(rss, fds, threads, dt=13.0):
        return [(i * dt, r, f, t) for i, (r, f, t) in enumerate(zip(rss, fds, threads))]
    flat = [12800] * 6
    cases = [
        ("steady server", short_verdict("server", series(flat, [14] * 6, [3] * 6)), True),
        ("one straggler fd at the end", short_verdict("n1", series(flat, [6, 6, 6, 6, 6, 7], [4] * 6)), True),
        ("one straggler thread at the start", short_verdict("n1", series(flat, [6] * 6, [5, 4, 4, 4, 4, 4])), True),
        ("fd leak of one per take", short_verdict("n2", series(flat, [6, 7, 8, 9, 10, 11], [4] * 6)), False),
        ("thread leak of one every other take", short_verdict("n3", series(flat, [6] * 6, [4, 4, 5, 5, 6, 6])), False),
        ("server RSS +20 MiB in a minute", short_verdict("server", series([12800 + i * 4096 for i in range(6)],
                                                                         [14] * 6, [3] * 6)), False),
        ("node RSS +20 MiB in a minute (not judged)", short_verdict("n1", series([80000 + i * 4096 for i in range(6)],
                                                                                [6] * 6, [4] * 6)), True),
        ("too few idle samples", short_verdict("server", series(flat[:2], [14] * 2, [3] * 2)), False),
        ("long run: server RSS +20 MiB/h", verdict("server", series([12800 + i * 20 * 1024 * 60 // 3600
                                                                     for i in range(60)], [14] * 60, [3] * 60, 60.0)),
         False),
        ("long run: node within the known allocator growth", verdict("n1", series([80000 + i * 16 * 1024 * 60 // 3600
                                                                                  for i in range(60)], [6] * 60,
                                                                                 [4] * 60, 60.0)), True),
        ("short run: a trend is not judged", verdict("server", series([12800 + i * 4096 for i in range(6)],
                                                                      [14] * 6, [3] * 6), judge=False), True),
    ]
    wrong = 0
    for name, v, expect_ok in cases:
        good = v["ok"] == expect_ok
        wrong += not good
        print("%-4s %-50s ok=%s (expected %s) %s" % ("ok" if good else "FAIL", name, v["ok"], expect_ok,
                                                    "; ".join(v.get("problems", []))))
    print("soak verdicts: %d passed, %d failed" % (len(cases) - wrong, wrong))
    return wrong


def main():
    if "--self-test" in sys.argv[1:]:
        return 1 if self_test() else 0
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--build", default=os.environ.get("SWIMCAP_BINARY_DIR", "build/release"))
    p.add_argument("--minutes", type=float, default=30.0)
    p.add_argument("--take", type=float, default=20.0, help="seconds per take")
    p.add_argument("--idle", type=float, default=4.0, help="seconds between takes")
    p.add_argument("--warmup", type=int, default=2, help="takes left out of the trend")
    p.add_argument("--csv", help="write every sample here")
    p.add_argument("--json", help="write the verdicts here")
    p.add_argument("--keep", action="store_true")
    p.add_argument("--node-env", action="append", default=[], metavar="NAME=VALUE",
                   help="diagnostic: extra environment of the node processes (e.g. MALLOC_ARENA_MAX=1)")
    p.add_argument("--no-takes", action="store_true",
                   help="diagnostic: connected, synced and idle the whole time (sampled every 10 s): "
                        "tells growth over time from growth per take")
    p.add_argument("--short", action="store_true",
                   help="the bounded check of make check (docstring): --takes takes of 6 s, 2 s idle")
    p.add_argument("--takes", type=int, default=6, help="--short: number of takes")
    args = p.parse_args()
    if args.short:
        args.take, args.idle, args.warmup = 6.0, 2.0, 1
    if os.environ.get("SOAK_MINUTES") and not args.short:
        args.minutes = float(os.environ["SOAK_MINUTES"])
    if not labmod.can_use_netns("scso%d" % (os.getpid() % 10000)):
        print("SKIP: tests/soak needs root for network namespaces (run as root; CI does)")
        return labmod.SKIP
    lab = Lab(args.build, tag="soak", orphan_timeout_ms=60000, keep=args.keep)
    if args.node_env:
        lab.node_env = dict(os.environ, **dict(kv.split("=", 1) for kv in args.node_env))
    labmod.install_signal_teardown([lab])
    samples = []   # (t_s, phase, take, daemon, rss, fds, threads)
    cams = []      # (t_s, take, key, queue_depth, drops)
    post_take = {}  # daemon -> [(t_s, rss, fds, threads)]
    takes = []
    failures = []
    t_start = time.monotonic()
    try:
        lab.setup_network()
        for node_id, c, off, drift in NODE_SPECS:
            lab.add_node(node_id, c, off, drift)
        lab.start_server()
        for n in lab.nodes:
            n.start()
        lab.wait_synced(3)
        time.sleep(2.0)
        daemons = lambda: [("server", lab.server)] + [(n.id, n.proc) for n in lab.nodes]  # noqa: E731

        def sample(phase, take_no):
            t = time.monotonic() - t_start
            for name, proc in daemons():
                s = proc_sample(proc.pid)
                if s is None:
                    failures.append("%s is gone (exit %s)" % (name, proc.popen.poll()))
                    continue
                samples.append((t, phase, take_no, name) + s)
            st = lab.ctl_json("status", check=False)
            for key, (q, d) in camera_status(st).items():
                cams.append((t, take_no, key, q, d))
            return t

        end = t_start + args.minutes * 60
        k = 0
        if not args.short:
            print("== swimcap soak: %.1f min, takes of %.0f s, %.0f s apart (3 nodes x 2 sim cameras)"
                  % (args.minutes, args.take, args.idle))
        while args.no_takes and time.monotonic() < end and not failures:
            k += 1
            t = sample("idle", k)
            if t > 30:
                for name, _ in daemons():
                    last = next((x for x in reversed(samples) if x[3] == name), None)
                    post_take.setdefault(name, []).append((t, last[4], last[5], last[6]))
            time.sleep(10.0)
        def more_takes():
            if args.short:
                return k < args.takes
            return time.monotonic() + args.take + args.idle < end

        if args.short:
            print("== swimcap soak --short: %d takes of %.0f s (3 nodes x 2 sim cameras)" % (args.takes, args.take))
        while not args.no_takes and more_takes() and not failures:
            k += 1
            out, folder = lab.start_take("soak%04d" % k)
            t0 = out["t0_ns"]
            take_end = time.monotonic() + args.take
            while time.monotonic() < take_end:
                sample("take", k)
                time.sleep(1.0)
            stop = lab.stop_take()
            if stop is None:
                failures.append("take %d: stop failed: %s" % (k, lab.ctl("stop", check=False).stdout.strip()[:200]))
                break
            t1 = json.load(open(stop["manifest"]))["take"]["t1_ns"]
            # Reconcile the take (ground truth is rewritten when the next take arms).
            captured = written = unexplained = bad_files = 0
            drops = {}
            for n in lab.nodes:
                d = os.path.join(lab.take_dir(n, folder), n.id)
                info = json.load(open(os.path.join(d, "session.json")))
                for cam, _ in n.cameras:
                    a = account_camera(n.id, cam, 0, d, n.incarnations[-1]["truth_dir"],
                                       (info.get("t0_ns") or t0, info.get("t1_ns") or t1))
                    captured += a.captured
                    written += a.written
                    unexplained += a.unexplained + a.wrong_side
                    bad_files += a.files_total - a.files_valid
                    for r, v in a.dropped.items():
                        drops[r] = drops.get(r, 0) + v
            # Idle values: the smallest of each measure through the idle gap.
            idle_end = time.monotonic() + args.idle
            first_idle = len(samples)
            while True:
                t = sample("idle", k)
                if time.monotonic() >= idle_end:
                    break
                time.sleep(0.5)
            for name, _ in daemons():
                mine = [s for s in samples[first_idle:] if s[3] == name]
                if mine and k > args.warmup:
                    post_take.setdefault(name, []).append(
                        (t, min(s[4] for s in mine), min(s[5] for s in mine), min(s[6] for s in mine)))
            rss = {nm: v[-1][1] for nm, v in post_take.items() if k > args.warmup}
            print("  take %3d: %5d frames captured, %5d written, drops %s, unexplained %d, bad files %d | idle RSS MiB %s"
                  % (k, captured, written, drops or 0, unexplained, bad_files,
                     " ".join("%s %.1f" % (nm, v / 1024) for nm, v in sorted(rss.items())) or "(warm-up)"))
            takes.append({"take": k, "captured": captured, "written": written, "drops": drops,
                          "unexplained": unexplained, "bad_files": bad_files})
            if unexplained or bad_files:
                failures.append("take %d: %d frames unaccounted, %d media files do not open" % (k, unexplained, bad_files))
    finally:
        lab.close()
    seconds = time.monotonic() - t_start
    span = max((v[-1][0] - v[0][0] for v in post_take.values() if v), default=0.0)
    judge_trend = not args.short and span >= TREND_MIN_SECONDS
    verdicts = [verdict(name, series, judge_trend) for name, series in sorted(post_take.items())]
    shorts = [short_verdict(name, series) for name, series in sorted(post_take.items())] if args.short else []
    print()
    print("%-7s %8s %8s %14s %14s %6s %6s %9s %9s  %s" % ("daemon", "RSS0 MiB", "RSS1 MiB", "RSS KiB/h", "lo95 KiB/h",
                                                          "fds", "fds1", "threads", "threads1", "verdict"))
    for v in verdicts:
        if "rss_kib" not in v:
            print("%-7s %s" % (v["daemon"], v.get("note")))
            continue
        r, f, th = v["rss_kib"], v["fds"], v["threads"]
        print("%-7s %8.1f %8.1f %14.0f %14.0f %6d %6d %9d %9d  %s" % (
            v["daemon"], r["first"] / 1024, r["last"] / 1024, r["slope_per_h"], r["slope_lo95_per_h"],
            f["first"], f["last"], th["first"], th["last"],
            ("FAIL: " + "; ".join(v["problems"])) if not v["ok"] else
            ("XFAIL: " + "; ".join(v["expected"])) if v.get("expected") else
            ("trend not judged (%.1f of %d min)" % (span / 60, TREND_MIN_SECONDS // 60)) if v.get("judged") is False
            else "ok"))
    if not judge_trend:
        print("trends over %.1f min are printed, not judged (a trend needs %d min after warm-up: make soak)"
              % (span / 60, TREND_MIN_SECONDS // 60))
    for v in shorts:
        print("%-7s idle fds %s, threads %s, RSS MiB %s%s  %s" % (
            v["daemon"], v.get("fds_idle"), v.get("threads_idle"),
            [round(x / 1024, 1) for x in v.get("rss_idle_kib", [])],
            " (limit +%.0f MiB)" % (v["rss_limit_kib"] / 1024) if "rss_limit_kib" in v else " (not judged)",
            "FAIL: " + "; ".join(v["problems"]) if v["problems"] else "ok"))
    qmax = max((c[3] for c in cams if isinstance(c[3], (int, float))), default=None)
    print("takes %d in %.1f min; max camera queue depth %s; frames captured %d, written %d, drops %s"
          % (len(takes), seconds / 60, qmax, sum(t["captured"] for t in takes), sum(t["written"] for t in takes),
             {r: sum(t["drops"].get(r, 0) for t in takes) for t in takes for r in t["drops"]} or 0))
    if args.csv:
        with open(args.csv, "w") as f:
            f.write("t_s,phase,take,daemon,rss_kib,fds,threads\n")
            for s in samples:
                f.write("%.2f,%s,%d,%s,%d,%d,%d\n" % s)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"minutes": seconds / 60, "short": args.short, "trend_judged": judge_trend, "takes": takes,
                       "verdicts": verdicts, "short_verdicts": shorts, "max_queue_depth": qmax,
                       "failures": failures}, f, indent=2)
    if len(takes) < args.warmup + 4 and not args.no_takes:
        failures.append("only %d takes: too short a run for a trend (need %d)" % (len(takes), args.warmup + 4))
    failures += ["%s: %s" % (v["daemon"], p) for v in verdicts + shorts for p in v.get("problems", [])]
    for f in failures:
        print("FAIL: %s" % f)
    for v in verdicts:
        for e in v.get("expected", []):
            print("XFAIL: %s: %s (%s)" % (v["daemon"], e, NODE_RSS_XFAIL_REASON))
    print("soak: %s" % ("passed" if not failures else "%d problem(s)" % len(failures)))
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""Hostile peers on the pool LAN against a live 3-node session (tests/chaos).

A "spy" host on the same bridge as the server and the nodes (network namespaces) plays
the attacker of docs/security.md's threat model: it sees every broadcast trigger, and can
send anything to any port. It does not hold the pre-shared key or the tokens. Checked:

  triggers   captured real datagrams replayed (same take, and a finished take's STOP),
             a captured datagram with one byte changed, forged STOPs for the running take
             signed with a wrong key, an unknown key id, truncated / bad-magic / oversized
             datagrams — all rejected by the node and counted by reason, exactly; and
             the take goes on to the operator's T1. Key-holder cases: a datagram delayed
             past the stale limit, sequences reordered inside the replay window (accepted
             once each, as RFC 4303 intends) and below it (too-old).
  control    the swimcapctl port is not reachable from the LAN; on the server host,
             requests without / with a wrong token change nothing and are counted.
  node port  a LAN host sending take commands on the node channel cannot arm, start or
             stop a take; a Hello naming an existing node (impersonation) is reported.
  console    no token / wrong token -> 401, foreign Origin -> 403, a DNS-rebinding Host ->
             refused, WebSocket upgrade without auth or with a foreign Origin refused,
             login brute force limited (429), malformed WebSocket frames close the socket
             with the right code and the console keeps serving.

Exit 0 passed (or only expected failures), 1 failed, 77 skipped (not root).
  security.py --build DIR [--keep]
"""
import argparse
import base64
import http.client
import json
import os
import socket
import struct
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import lab as labmod  # noqa: E402
import wire  # noqa: E402
from lab import Lab, now_ns  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
NODE_SPECS = [("n1", [("lat-1", 0)], -37.0, 40.0), ("n2", [("lat-3", 7.1)], 12.0, -80.0),
              ("n3", [("bottom-1", 19.9)], 250.0, 65.0)]

# check name -> why it fails today (product weakness, reported; not hidden).
EXPECTED_FAILURES = {}

RESULTS = []


def check(name, ok, detail=""):
    xf = EXPECTED_FAILURES.get(name)
    tag = ("ok   " if ok else "FAIL ") if not xf else ("XPASS" if ok else "XFAIL")
    print("  %s %s%s" % (tag, name, (": " + detail) if detail else ""))
    RESULTS.append((name, bool(ok), detail))
    return ok


# ---- helpers run inside the spy namespace (this file re-executed with --helper) ------------------

def helper_sniff(out_path, seconds):
    """Records every datagram broadcast to UDP 7702 on the LAN (what any host there sees)."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_BROADCAST, 1)
    s.bind(("0.0.0.0", 7702))
    s.settimeout(0.2)
    open(out_path + ".ready", "w").close()  # bound: the test may send now
    end = time.monotonic() + seconds
    with open(out_path, "w") as f:
        while time.monotonic() < end:
            try:
                d, _ = s.recvfrom(4096)
            except socket.timeout:
                continue
            f.write(d.hex() + "\n")
            f.flush()


def helper_send(target, hexfile):
    """Sends each hex line of `hexfile` as one datagram to host:port, 20 ms apart."""
    host, port = target.rsplit(":", 1)
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    for line in open(hexfile).read().split():
        s.sendto(bytes.fromhex(line), (host, int(port)))
        time.sleep(0.02)


def in_spy(lab, *argv, timeout=60):
    return lab.in_ns(lab.spy_ns, [sys.executable, os.path.abspath(__file__), "--helper"] + list(argv),
                     timeout=timeout, check=False)


def spy_python(lab, code, timeout=60):
    """Runs a small Python program on the spy host; returns (rc, stdout)."""
    r = lab.in_ns(lab.spy_ns, [sys.executable, "-c", code], timeout=timeout, check=False)
    return r.returncode, (r.stdout + r.stderr).strip()


# ---- trigger counters ---------------------------------------------------------------------------

def counts_of(take_dir, node):
    info = json.load(open(os.path.join(take_dir, node, "session.json")))
    out = {}
    for part in info.get("triggers", "").split():
        k, v = part.split("=")
        out[k] = int(v)
    return out, info


def delta(after, before):
    keys = set(after) | set(before)
    return {k: after.get(k, 0) - before.get(k, 0) for k in keys if after.get(k, 0) != before.get(k, 0)}


def test_triggers(lab, key):
    print("-- trigger datagrams from a LAN host without the key (and from a key holder)")
    sniffed = os.path.join(lab.work, "sniffed.hex")
    sniffer = lab.spawn("sniffer", lab.spy_ns, [sys.executable, os.path.abspath(__file__), "--helper", "sniff",
                                                sniffed, "12"])
    # Python starting in a namespace takes well over 0.5 s on a loaded box: wait until bound.
    deadline = time.monotonic() + 10
    while not os.path.exists(sniffed + ".ready") and time.monotonic() < deadline:
        time.sleep(0.05)
    out_a, folder_a = lab.start_take("a")
    time.sleep(1.5)
    stop_a = lab.stop_take()
    time.sleep(1.0)
    sniffer.popen.wait(timeout=20)
    caps = [bytes.fromhex(x) for x in open(sniffed).read().split()]
    opened = [wire.open_datagram(d) for d in caps]
    starts = [d for d, o in zip(caps, opened) if o and o["action"] == wire.TRIGGER_START and o["take_id"] == out_a["take"]]
    stops = [d for d, o in zip(caps, opened) if o and o["action"] == wire.TRIGGER_STOP and o["take_id"] == out_a["take"]]
    check("the spy sees the server's broadcast triggers (START and STOP of take a)", starts and stops,
          "%d datagrams, %d START, %d STOP" % (len(caps), len(starts), len(stops)))
    dir_a = lambda n: os.path.join(lab.take_dir(lab.node(n), folder_a))  # noqa: E731
    base1, _ = counts_of(dir_a("n1"), "n1")
    base2, _ = counts_of(dir_a("n2"), "n2")

    out_b, folder_b = lab.start_take("b")
    take_b = out_b["take"]
    time.sleep(0.8)
    now = now_ns()
    wrong_key = os.urandom(32)
    hostile = []
    expect = {}

    def add(d, reason):
        hostile.append(d)
        expect[reason] = expect.get(reason, 0) + 1

    # Without the key.
    if stops:
        add(stops[0], "replayed")                       # take a's STOP again (captured bytes)
        t = bytearray(stops[0])
        t[20] ^= 0x01                                    # one payload byte changed
        add(bytes(t), "bad-mac")
    if starts:
        add(starts[-1], "replayed")
    forged = wire.seal(1, wrong_key, wire.signed_payload("server", 2**62, now,
                                                         wire.trigger(wire.TRIGGER_STOP, take_b, now, 999)))
    add(forged, "bad-mac")                               # a STOP for the running take, wrong key
    add(wire.seal(7, wrong_key, wire.signed_payload("server", 2**62 + 1, now,
                                                    wire.trigger(wire.TRIGGER_STOP, take_b, now, 1000))),
        "unknown-key")
    add(forged[:20], "truncated")
    add(b"XXXX" + forged[4:], "bad-magic")
    add(forged + b"\0" * 1500, "oversized")
    # Key holder (a node of the session, or a legitimate datagram delayed in the network):
    # sender ids of their own so the real server's replay window is untouched; take "probe".
    k = lambda sender, seq, st, act=wire.TRIGGER_START: wire.seal(  # noqa: E731
        1, key, wire.signed_payload(sender, seq, st, wire.trigger(act, "probe", now + 10**9, seq)))
    add(k("probe-ok", 5, now), "accepted")              # positive control: this encoding is right
    add(k("probe-stale", 5, now - 10 * 10**9), "stale")  # sent 10 s ago
    add(k("probe-order", 100, now), "accepted")
    add(k("probe-order", 90, now), "accepted")          # reordered inside the 64-wide window
    add(k("probe-order", 90, now), "replayed")
    add(k("probe-order", 10, now), "too-old")            # below the window
    hexfile = os.path.join(lab.work, "hostile.hex")
    with open(hexfile, "w") as f:
        f.write("\n".join(d.hex() for d in hostile) + "\n")
    r = in_spy(lab, "send", "%s:7702" % lab.node("n1").addr, hexfile)
    check("spy sent %d hostile datagrams to n1" % len(hostile), r.returncode == 0, r.stderr.strip()[:200])
    time.sleep(2.0)
    stop_b = lab.stop_take()
    time.sleep(1.0)
    dir_b = lambda n: os.path.join(lab.take_dir(lab.node(n), folder_b))  # noqa: E731
    after1, info1 = counts_of(dir_b("n1"), "n1")
    after2, _ = counts_of(dir_b("n2"), "n2")
    # n2 saw the same legitimate traffic; n1's extra counts are the attack, exactly.
    d1, d2 = delta(after1, base1), delta(after2, base2)
    attack = {kk: d1.get(kk, 0) - d2.get(kk, 0) for kk in set(d1) | set(d2)}
    attack = {kk: v for kk, v in attack.items() if v}
    for reason in sorted(set(expect) | set(attack)):
        check("n1 counted %s: %d" % (reason, expect.get(reason, 0)), attack.get(reason, 0) == expect.get(reason, 0),
              "counted %d" % attack.get(reason, 0))
    sm = json.load(open(stop_b["manifest"])) if stop_b and stop_b.get("manifest") else {}
    t1 = sm.get("take", {}).get("t1_ns")
    check("n1's take b ended at the operator's T1, not at a forged STOP",
          info1.get("stop_reason") == "stop" and info1.get("t1_ns") == t1,
          "t1 %s vs server %s, reason %s" % (info1.get("t1_ns"), t1, info1.get("stop_reason")))
    log = open(lab.node("n1").proc.log_path, errors="replace").read()
    check("n1 logged every rejection with its reason", log.count("trigger rejected") >= sum(
        v for kk, v in expect.items() if kk != "accepted"), "%d log lines" % log.count("trigger rejected"))


# ---- TCP: control port and node port ---------------------------------------------------------------

SPY_TCP = r'''
import socket, struct, sys, json
host, port, hexbody = sys.argv[1], int(sys.argv[2]), sys.argv[3]
s = socket.create_connection((host, port), timeout=3)
for part in hexbody.split(","):
    s.sendall(bytes.fromhex(part))
data = b""
s.settimeout(3)
try:
    while True:
        c = s.recv(65536)
        if not c: break
        data += c
except Exception as e:
    pass
print(data.hex())
'''


def tcp_exchange(lab, ns, host, port, bodies):
    code = "import sys; sys.argv = ['x', %r, %r, %r]\n" % (host, str(port), ",".join(b.hex() for b in bodies)) + SPY_TCP
    r = lab.in_ns(ns, [sys.executable, "-c", code], check=False, timeout=30)
    return r.returncode, r.stdout.strip(), r.stderr.strip()


def frames_of(hexdata):
    b = bytes.fromhex(hexdata) if hexdata else b""
    out, i = [], 0
    while i + 4 <= len(b):
        n = struct.unpack(">I", b[i:i + 4])[0]
        out.append(b[i + 4:i + 4 + n])
        i += 4 + n
    return out


def test_tcp(lab):
    print("-- unauthenticated TCP clients")
    st0 = lab.ctl_json("status")
    takes0 = lab.ctl_json("takes").get("takes", [])
    # 1. The control port listens on the server's loopback only.
    rc, out, err = tcp_exchange(lab, lab.spy_ns, lab.server_addr, 7703,
                                [wire.control_frame({"command": "start", "name": "evil"})])
    check("control port 7703 is not reachable from the LAN", rc != 0 and ("refused" in err or "timed out" in err),
          (err.splitlines() or [""])[-1][:120])
    # 2. On the server host: no token, wrong token.
    attempts = [{"command": "start", "name": "evil"}, {"command": "status"},
                {"command": "stop", "token": "0" * 32}, {"command": "abort", "token": lab.token[:-1] + "x"},
                {"command": "start", "name": "evil2", "token": ""}]
    refused = 0
    for a in attempts:
        rc, out, err = tcp_exchange(lab, lab.server_ns, "127.0.0.1", 7703, [wire.control_frame(a)])
        replies = [json.loads(f) for f in frames_of(out)]
        if replies and replies[0].get("ok") is False and "nodes" not in replies[0]:
            refused += 1
    check("control requests without the right token refused (%d)" % len(attempts), refused == len(attempts),
          "%d refused" % refused)
    # 3. The node port, from the LAN: take commands before and after a Hello.
    bodies = [wire.frame(wire.envelope_take_command(1, wire.TAKE_ARM, "900", "evil", "chaos/900_evil"))]
    rc, out, err = tcp_exchange(lab, lab.spy_ns, lab.server_addr, 7700, bodies)
    check("node port: a take command instead of a Hello is answered with an error and the connection closed",
          rc == 0 and len(frames_of(out)) >= 1, "%d reply frames" % len(frames_of(out)))
    bodies = [wire.frame(wire.envelope_hello("spy")),
              wire.frame(wire.envelope_take_command(2, wire.TAKE_ARM, "901", "evil", "chaos/901_evil")),
              wire.frame(wire.envelope_take_command(3, wire.TAKE_START, "901", "", "", now_ns())),
              wire.frame(wire.envelope_take_command(4, wire.TAKE_STOP, "901", "", "", now_ns()))]
    rc, out, err = tcp_exchange(lab, lab.spy_ns, lab.server_addr, 7700, bodies)
    time.sleep(0.5)
    st1 = lab.ctl_json("status")
    takes1 = lab.ctl_json("takes").get("takes", [])
    check("no take was armed, started or stopped by the unauthenticated clients",
          st1.get("state") == st0.get("state") == "idle" and len(takes1) == len(takes0),
          "state %s, takes %d -> %d" % (st1.get("state"), len(takes0), len(takes1)))
    check("the server counted the rejected control requests",
          st1.get("control_rejected", 0) - st0.get("control_rejected", 0) >= len(attempts),
          "control_rejected %s -> %s" % (st0.get("control_rejected"), st1.get("control_rejected")))
    # 4. Impersonation: a Hello naming n1 from the spy's address.
    rc, out, err = tcp_exchange(lab, lab.spy_ns, lab.server_addr, 7700, [wire.frame(wire.envelope_hello("n1"))])
    events = open(os.path.join(lab.work, "server", lab.session, "session.jsonl"), errors="replace").read()
    from_spy = [json.loads(line) for line in events.splitlines()
                if '"node":"n1"' in line and lab.spy_addr + ":" in line and "reconnected" in line]
    check("a LAN host without the key cannot take over a node's connection (Hello as n1)", not from_spy,
          "server accepted n1 from %s" % (from_spy[0]["peer"] if from_spy else "-"))
    replies = [wire.envelope_kind(f) for f in frames_of(out)]
    check("the server challenges the spy first and refuses its unsigned Hello as n1",
          replies[:1] == ["hello_challenge"] and "hello_reply_refused" in replies, "replies %s" % replies)
    st3 = lab.ctl_json("status")
    check("the server counted the refused Hellos (spy, n1 impersonation)",
          st3.get("hello_auth_rejected", 0) - st0.get("hello_auth_rejected", 0) >= 2,
          "hello_auth_rejected %s -> %s" % (st0.get("hello_auth_rejected"), st3.get("hello_auth_rejected")))
    # Whatever happened, the real n1 must be back in the registry (it reconnects with backoff).
    deadline = time.monotonic() + 10
    back = False
    while time.monotonic() < deadline and not back:
        st2 = lab.ctl_json("status")
        n1 = next((n for n in st2.get("nodes", []) if n.get("node") == "n1"), {})
        back = n1.get("connected") and n1.get("address", "").startswith(lab.node("n1").addr + ":")
        time.sleep(0.5)
    check("after the impersonation attempt the real n1 is connected in the server's registry", back,
          "n1: connected %s, address %s" % (n1.get("connected"), n1.get("address")))


# ---- console ---------------------------------------------------------------------------------------------

CONSOLE_CLIENT = r'''
import http.client, json, sys, socket, base64, os, struct
host, port, token = sys.argv[1], int(sys.argv[2]), sys.argv[3]
out = {}
def req(method, path, headers=None, body=None):
    c = http.client.HTTPConnection(host, port, timeout=5)
    h = {"Host": "%s:%d" % (host, port)}
    h.update(headers or {})
    c.request(method, path, body=body, headers=h)
    r = c.getresponse()
    data = r.read()
    c.close()
    return r.status
bearer = {"Authorization": "Bearer " + token}
jsn = {"Content-Type": "application/json"}
out["state_no_token"] = req("GET", "/api/state")
out["state_wrong_token"] = req("GET", "/api/state", {"Authorization": "Bearer " + "x" * len(token)})
out["state_ok"] = req("GET", "/api/state", bearer)
out["start_no_token"] = req("POST", "/api/take/start", jsn, json.dumps({"name": "evil"}))
out["start_foreign_origin"] = req("POST", "/api/take/start", dict(bearer, Origin="http://evil.example", **jsn),
                                  json.dumps({"name": "evil"}))
out["state_rebinding_host"] = req("GET", "/api/state", dict(bearer, Host="evil.example.com:%d" % port))
out["start_rebinding_host"] = req("POST", "/api/take/start", dict(bearer, Host="evil.example.com", **jsn),
                                  json.dumps({"name": "evil"}))
out["stop_get"] = req("GET", "/api/take/stop", bearer)
logins = [req("POST", "/api/login", dict(jsn, Origin="http://%s:%d" % (host, port)), json.dumps({"token": "guess%d" % i}))
          for i in range(12)]
out["login_bruteforce"] = logins

def ws(headers, frames=(), read=True):
    s = socket.create_connection((host, port), timeout=5)
    key = base64.b64encode(os.urandom(16)).decode()
    h = {"Host": "%s:%d" % (host, port), "Upgrade": "websocket", "Connection": "Upgrade",
         "Sec-WebSocket-Key": key, "Sec-WebSocket-Version": "13"}
    h.update(headers)
    s.sendall(("GET /ws HTTP/1.1\r\n" + "".join("%s: %s\r\n" % kv for kv in h.items()) + "\r\n").encode())
    resp = b""
    while b"\r\n\r\n" not in resp:
        c = s.recv(4096)
        if not c: break
        resp += c
    status = int(resp.split(b" ")[1]) if resp else 0
    rest = resp.split(b"\r\n\r\n", 1)[1] if b"\r\n\r\n" in resp else b""
    if status != 101:
        s.close()
        return status, None
    for f in frames:
        s.sendall(f)
    # Read until the server's close frame (opcode 8) or EOF; return its code.
    buf = rest
    code = None
    s.settimeout(5)
    try:
        while code is None:
            while len(buf) >= 2:
                ln = buf[1] & 0x7F
                off = 2
                if ln == 126: ln = struct.unpack(">H", buf[2:4])[0]; off = 4
                elif ln == 127: ln = struct.unpack(">Q", buf[2:10])[0]; off = 10
                if len(buf) < off + ln: break
                op, payload = buf[0] & 0x0F, buf[off:off + ln]
                buf = buf[off + ln:]
                if op == 8:
                    code = struct.unpack(">H", payload[:2])[0] if len(payload) >= 2 else 1005
                    break
            if code is not None: break
            c = s.recv(65536)
            if not c: code = -1; break
            buf += c
    except socket.timeout:
        code = -2
    s.close()
    return status, code

def frame(op, payload, mask=True):
    b = bytes([0x80 | op])
    n = len(payload)
    mbit = 0x80 if mask else 0
    if n < 126: b += bytes([mbit | n])
    elif n < 65536: b += bytes([mbit | 126]) + struct.pack(">H", n)
    else: b += bytes([mbit | 127]) + struct.pack(">Q", n)
    if mask:
        m = os.urandom(4)
        b += m + bytes(c ^ m[i % 4] for i, c in enumerate(payload))
    else:
        b += payload
    return b

origin = {"Origin": "http://%s:%d" % (host, port)}
out["ws_no_auth"] = ws(origin)[0]
out["ws_foreign_origin"] = ws(dict(bearer, Origin="http://evil.example"))[0]
out["ws_rebinding_host"] = ws(dict(bearer, Host="evil.example.com", Origin="http://evil.example.com"))[0]
out["ws_binary"] = ws(dict(bearer, **origin), [frame(2, b"\x00\x01")])
out["ws_bad_json"] = ws(dict(bearer, **origin), [frame(1, b"{not json")])
out["ws_unknown_type"] = ws(dict(bearer, **origin), [frame(1, b'{"type": "start", "name": "evil"}')])
out["ws_oversized"] = ws(dict(bearer, **origin), [frame(1, b'{"type": "ping", "x": "' + b"a" * 8000 + b'"}')])
out["ws_unmasked"] = ws(dict(bearer, **origin), [frame(1, b'{"type": "ping"}', mask=False)])
out["state_ok_after"] = req("GET", "/api/state", bearer)
print(json.dumps(out))
'''


def test_console(lab):
    print("-- operator console from a LAN host")
    token_path = os.path.join(lab.work, "server", "console.token")
    token = open(token_path).read().strip() if os.path.exists(token_path) else None
    if not token:
        check("console token file written by the server", False, token_path)
        return
    code = "import sys; sys.argv = ['x', %r, %r, %r]\n" % (lab.server_addr, str(lab.console_port), token) + CONSOLE_CLIENT
    r = lab.in_ns(lab.spy_ns, [sys.executable, "-c", code], check=False, timeout=120)
    if r.returncode != 0:
        check("console client ran", False, r.stderr.strip()[-300:])
        return
    o = json.loads(r.stdout)
    print("    %s" % json.dumps(o))
    check("GET /api/state without a token -> 401", o["state_no_token"] == 401, str(o["state_no_token"]))
    check("GET /api/state with a wrong token -> 401", o["state_wrong_token"] == 401, str(o["state_wrong_token"]))
    check("GET /api/state with the token -> 200 (positive control)", o["state_ok"] == 200, str(o["state_ok"]))
    check("POST /api/take/start without a token -> 401", o["start_no_token"] == 401, str(o["start_no_token"]))
    check("POST /api/take/start with a foreign Origin -> 403", o["start_foreign_origin"] == 403,
          str(o["start_foreign_origin"]))
    check("DNS rebinding Host (evil.example.com) refused on GET and POST",
          o["state_rebinding_host"] in (400, 403, 421) and o["start_rebinding_host"] in (400, 403, 421),
          "%s, %s" % (o["state_rebinding_host"], o["start_rebinding_host"]))
    check("GET on an action -> 405", o["stop_get"] == 405, str(o["stop_get"]))
    lb = o["login_bruteforce"]
    check("login brute force: wrong tokens 401, then 429", lb[0] == 401 and 429 in lb, str(lb))
    check("WebSocket upgrade without auth refused (401)", o["ws_no_auth"] == 401, str(o["ws_no_auth"]))
    check("WebSocket upgrade with a foreign Origin refused (403)", o["ws_foreign_origin"] == 403,
          str(o["ws_foreign_origin"]))
    check("WebSocket upgrade with a rebinding Host refused", o["ws_rebinding_host"] in (400, 403, 421),
          str(o["ws_rebinding_host"]))
    for name, codes in (("ws_binary", (1003,)), ("ws_bad_json", (1003,)), ("ws_unknown_type", (1008,)),
                        ("ws_oversized", (1009,)), ("ws_unmasked", (1002, -1))):
        st, c = o[name]
        check("WebSocket %s: accepted, then closed with %s" % (name[3:], "/".join(map(str, codes))),
              st == 101 and c in codes, "status %s close %s" % (st, c))
    check("the console keeps serving after the hostile clients", o["state_ok_after"] == 200, str(o["state_ok_after"]))
    st = lab.ctl_json("status")
    check("no take was started through the console by the hostile requests", st.get("state") == "idle", st.get("state"))


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--build", default=os.environ.get("SWIMCAP_BINARY_DIR", "build/release"))
    p.add_argument("--keep", action="store_true")
    p.add_argument("--helper", nargs="*")
    args, _ = p.parse_known_args()
    if args.helper is not None:
        if args.helper[0] == "sniff":
            helper_sniff(args.helper[1], float(args.helper[2]))
        elif args.helper[0] == "send":
            helper_send(args.helper[1], args.helper[2])
        return 0
    if not labmod.can_use_netns("scse%d" % (os.getpid() % 10000)):
        print("SKIP: tests/chaos/security.py needs root for network namespaces (CI runs as root)")
        return labmod.SKIP
    lab = Lab(args.build, tag="secu", keep=args.keep, console=True)
    labmod.install_signal_teardown([lab])
    try:
        lab.setup_network()
        for node_id, cams, off, drift in NODE_SPECS:
            lab.add_node(node_id, cams, off, drift)
        lab.session = "chaos"
        lab.start_server()
        for n in lab.nodes:
            n.start()
        lab.wait_synced(3)
        time.sleep(1.5)
        test_triggers(lab, wire.parse_key(lab.key))
        test_tcp(lab)
        test_console(lab)
    finally:
        lab.close()
    failed = [r for r in RESULTS if not r[1] and r[0] not in EXPECTED_FAILURES]
    for name, ok, _ in RESULTS:
        if not ok and name in EXPECTED_FAILURES:
            print("XFAIL %s: %s" % (name, EXPECTED_FAILURES[name]))
    print("security: %d checks, %d failed" % (len(RESULTS), len(failed)))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())

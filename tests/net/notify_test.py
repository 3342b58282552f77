#!/usr/bin/env python3
"""systemd notification and reload of both daemons, for real (no systemd needed).

The test owns a unix datagram socket and starts swimcap-server and a swimcap-client session
node with NOTIFY_SOCKET pointing at it (what systemd does for Type=notify units) and
WATCHDOG_USEC set (WatchdogSec=). It asserts, per daemon, that READY=1 arrives (the server
once it listens, the node once the server accepted its Hello), that WATCHDOG=1 pings come
at about half the interval, that STATUS= lines say what the daemon is doing, and that
STOPPING=1 arrives on SIGTERM. For the server it also checks SIGHUP: a changed lead is
applied live, a changed port is reported as needing a restart, and a broken file keeps the
running config with an error naming the file and line. And `swimcap-server --check` finds a
taken port and a bad config. Loopback only; every process is stopped by its PID.

  notify_test.py --build build/release
"""
import argparse, json, os, signal, socket, subprocess, sys, tempfile, time

FAILS = []


def check(what, cond, detail=""):
    print(("ok: " if cond else "FAIL: ") + what + ("" if cond else f" ({detail})"))
    if not cond:
        FAILS.append(what)


class Notify:
    """The systemd side: a datagram socket collecting sd_notify messages."""

    def __init__(self, path):
        self.path = path
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.sock.bind(path)
        self.messages = []  # (monotonic time, {key: value})

    def pump(self, seconds):
        end = time.monotonic() + seconds
        while True:
            left = end - time.monotonic()
            if left <= 0:
                return
            self.sock.settimeout(left)
            try:
                data = self.sock.recv(4096)
            except socket.timeout:
                return
            fields = dict(line.split("=", 1) for line in data.decode().splitlines() if "=" in line)
            self.messages.append((time.monotonic(), fields))

    def wait_for(self, key, value=None, timeout=15.0, after=0):
        """Index of the first message at or after `after` with key (=value); -1 on timeout."""
        end = time.monotonic() + timeout
        while True:
            for i in range(after, len(self.messages)):
                f = self.messages[i][1]
                if key in f and (value is None or f[key] == value):
                    return i
            if time.monotonic() >= end:
                return -1
            self.pump(min(0.1, max(0.0, end - time.monotonic())))

    def times(self, key, after=0):
        return [t for t, f in self.messages[after:] if key in f]


def free_port(kind=socket.SOCK_STREAM):
    s = socket.socket(socket.AF_INET, kind)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def write_config(path, lead_ms, node_port, clock_port, ctl_port, work, key, token, broken=False):
    text = f"""[session]
name = "notify"
node_output_root = "{work}/nodes"
log_dir = "{work}/server"
[network]
bind = "127.0.0.1"
node_port = {node_port}
clock_port = {clock_port}
trigger_targets = ["127.0.0.1:{free_port(socket.SOCK_DGRAM)}"]
[control]
port = {ctl_port}
token = "{token}"
[trigger]
start_lead_ms = {lead_ms}
[security]
key = "{key}"
"""
    if broken:
        text = text.replace("[trigger]\n", "[trigger]\nstop_lead_ms = = 3\n")
    with open(path, "w") as f:
        f.write(text)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--build", required=True)
    args = p.parse_args()
    build = os.path.abspath(args.build)
    server_exe = os.path.join(build, "server/swimcap-server")
    node_exe = os.path.join(build, "client/swimcap-client")
    here = os.path.dirname(os.path.abspath(__file__))
    work = tempfile.mkdtemp(prefix="swimcap-notify.")
    procs = []
    try:
        key = "hex:" + os.urandom(32).hex()
        token = os.urandom(16).hex()
        node_port, clock_port, ctl_port = free_port(), free_port(socket.SOCK_DGRAM), free_port()
        cfg = os.path.join(work, "server.toml")
        write_config(cfg, 250, node_port, clock_port, ctl_port, work, key, token)

        # ---- swimcap-server --check ------------------------------------------------------
        out = subprocess.run([server_exe, "--check", "--config", cfg, "--write-test-mib", "0"],
                             capture_output=True, text=True, timeout=60)
        check("server --check passes the config and finds the ports free",
              "ok   config" in out.stdout or "ok config" in out.stdout.replace("  ", " "), out.stdout)
        holder = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        holder.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        holder.bind(("127.0.0.1", node_port))
        holder.listen(1)
        out = subprocess.run([server_exe, "--check", "--config", cfg, "--write-test-mib", "0"],
                             capture_output=True, text=True, timeout=60)
        holder.close()
        check("server --check fails on a taken node port and names the key",
              out.returncode == 1 and "network.node_port" in out.stdout and "FAIL ports" in out.stdout.replace("  ", " "),
              out.stdout)
        bad = os.path.join(work, "bad.toml")
        write_config(bad, 250, node_port, clock_port, ctl_port, work, key, "short")
        out = subprocess.run([server_exe, "--check", "--config", bad, "--write-test-mib", "0"],
                             capture_output=True, text=True, timeout=60)
        check("server --check fails on a bad config naming the key",
              out.returncode == 1 and "control.token" in out.stdout, out.stdout)

        # ---- server: READY, WATCHDOG, STATUS ---------------------------------------------
        srv_notify = Notify(os.path.join(work, "server.notify"))
        env = dict(os.environ, NOTIFY_SOCKET=srv_notify.path, WATCHDOG_USEC="600000")
        env.pop("WATCHDOG_PID", None)
        srv_log = open(os.path.join(work, "server.log"), "w+")
        server = subprocess.Popen([server_exe, "--config", cfg], env=env, stderr=srv_log, stdout=srv_log)
        procs.append(server)
        i = srv_notify.wait_for("READY", "1")
        check("server sent READY=1", i >= 0)
        check("server READY carries a STATUS line", i >= 0 and "session 'notify'" in srv_notify.messages[i][1].get("STATUS", ""),
              srv_notify.messages[i][1] if i >= 0 else None)
        srv_notify.pump(2.0)
        pings = srv_notify.times("WATCHDOG")
        check("server pings WATCHDOG=1 at about half of WATCHDOG_USEC (>= 4 in 2 s)", len(pings) >= 4, len(pings))

        # ---- server: SIGHUP reload -----------------------------------------------------------
        write_config(cfg, 400, node_port + 1 if node_port < 65535 else node_port - 1, clock_port, ctl_port, work, key, token)
        mark = len(srv_notify.messages)
        server.send_signal(signal.SIGHUP)
        r = srv_notify.wait_for("RELOADING", "1", after=mark)
        check("server sent RELOADING=1 on SIGHUP", r >= 0)
        check("server sent READY=1 after the reload", srv_notify.wait_for("READY", "1", after=max(r, mark)) >= 0)
        time.sleep(0.3)
        log = open(os.path.join(work, "server.log")).read()
        check("reload applied the new start lead live", "applied trigger.start_lead_ms 250 -> 400" in log, log[-800:])
        check("reload reports the port change as needing a restart",
              "needs a restart (ignored until then): network.node_port" in log, log[-800:])
        events = [json.loads(l) for l in open(os.path.join(work, "server/notify/session.jsonl"))]
        check("session log records config_reloaded", any(e["event"] == "config_reloaded" for e in events))
        write_config(cfg, 400, node_port, clock_port, ctl_port, work, key, token, broken=True)
        mark = len(srv_notify.messages)
        server.send_signal(signal.SIGHUP)
        check("server READY again after a failed reload", srv_notify.wait_for("READY", "1", after=mark) >= 0)
        time.sleep(0.3)
        log = open(os.path.join(work, "server.log")).read()
        check("a broken config on reload names the file and line and keeps the running config",
              "keeping the running configuration" in log and "server.toml" in log.split("reload:")[-1]
              and "14 | stop_lead_ms = = 3" in log.split("reload:")[-1],
              log[-800:])
        check("server still running after the failed reload", server.poll() is None)
        write_config(cfg, 400, node_port, clock_port, ctl_port, work, key, token)

        # ---- node: READY once connected, WATCHDOG, STATUS, STOPPING ----------------------------
        node_notify = Notify(os.path.join(work, "node.notify"))
        nenv = dict(os.environ, NOTIFY_SOCKET=node_notify.path, WATCHDOG_USEC="600000")
        nenv.pop("WATCHDOG_PID", None)
        node_cfg = os.path.join(work, "node.toml")
        with open(node_cfg, "w") as f:
            f.write(f"""[node]
name = "nn1"
output_root = "{work}/nodes"
reserve_mib = 16
[session]
server = "127.0.0.1"
server_port = {node_port}
clock_port = {clock_port}
trigger_port = {free_port(socket.SOCK_DGRAM)}
key = "{key}"
[[cameras]]
name = "cam0"
backend = "testpattern"
pixel_format = "gray"
width = 64
height = 48
fps = 25
""")
        node_log = open(os.path.join(work, "node.log"), "w+")
        node = subprocess.Popen([node_exe, "session", "--config", node_cfg], env=nenv, stderr=node_log, stdout=node_log)
        procs.append(node)
        i = node_notify.wait_for("READY", "1", timeout=20)
        status = node_notify.messages[i][1].get("STATUS", "") if i >= 0 else ""
        check("node sent READY=1", i >= 0, open(os.path.join(work, "node.log")).read()[-800:])
        check("node READY came once connected (STATUS says so)", "connected to 127.0.0.1" in status, status)
        node_notify.pump(2.0)
        check("node pings WATCHDOG=1 (>= 4 in 2 s)", len(node_notify.times("WATCHDOG")) >= 4,
              len(node_notify.times("WATCHDOG")))
        mark = len(node_notify.messages)
        node.send_signal(signal.SIGTERM)
        check("node sent STOPPING=1 on SIGTERM", node_notify.wait_for("STOPPING", "1", after=mark) >= 0)
        node.wait(timeout=20)
        check("node exited 0", node.returncode == 0, node.returncode)

        mark = len(srv_notify.messages)
        server.send_signal(signal.SIGTERM)
        check("server sent STOPPING=1 on SIGTERM", srv_notify.wait_for("STOPPING", "1", after=mark) >= 0)
        server.wait(timeout=20)
        check("server exited 0", server.returncode == 0, server.returncode)
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        if FAILS:
            for name in ("server.log", "node.log"):
                path = os.path.join(work, name)
                if os.path.exists(path):
                    print(f"---- {name}\n" + open(path).read()[-1500:])
        subprocess.run(["rm", "-rf", work])
    print(f"== net/notify: {len(FAILS)} failure(s)")
    return 1 if FAILS else 0


if __name__ == "__main__":
    sys.exit(main())

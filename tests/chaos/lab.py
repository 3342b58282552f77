"""A swimcap session lab for the fault matrix (tests/chaos) and the soak (tests/soak).

One swimcap-server and N capture nodes (swimcap-client-session with timing sim cameras),
each in its own network namespace on one bridge (TESTING.md "Several hosts on one
machine"), plus a "spy" namespace on the same LAN for the hostile peers of the security
checks. Everything the lab creates — namespaces, veths, the bridge, tmpfs and loop
mounts, blkio cgroups, processes — is recorded and removed by close(), even on failure;
processes are signalled by PID only, never by name.

Time: all namespaces share one CLOCK_MONOTONIC, which is the session timebase (the
server's CLOCK_MONOTONIC) and the sim cameras' true clock, so time.monotonic_ns() here
is directly comparable with every session_ns, T0/T1 and truth instant.
"""
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time

SKIP = 77
# Six pool cameras at 120x96 (tests/chaos/pool6_120x96.yaml): cheap enough to render live.
RIG = os.path.join(os.path.dirname(os.path.abspath(__file__)), "pool6_120x96.yaml")


class LabError(Exception):
    pass


def can_use_netns(prefix):
    """True when we are root and may create network namespaces."""
    if os.geteuid() != 0 or shutil.which("ip") is None:
        return False
    probe = prefix + "probe"
    if subprocess.run(["ip", "netns", "add", probe], capture_output=True).returncode != 0:
        return False
    subprocess.run(["ip", "netns", "del", probe], capture_output=True)
    return True


def run(cmd, check=True, timeout=30, **kw):
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, **kw)
    if check and r.returncode != 0:
        raise LabError("%s -> %d: %s" % (" ".join(cmd), r.returncode, (r.stderr or r.stdout).strip()[:400]))
    return r


def now_ns():
    return time.monotonic_ns()


class Proc:
    """A process the lab started (kept for its PID and its log file)."""

    def __init__(self, name, popen, log_path):
        self.name, self.popen, self.log_path = name, popen, log_path
        self.killed_at_ns = None

    @property
    def pid(self):
        return self.popen.pid

    def alive(self):
        return self.popen.poll() is None

    def kill9(self):
        """SIGKILL now; returns the monotonic instant just before the signal."""
        t = now_ns()
        if self.alive():
            os.kill(self.popen.pid, signal.SIGKILL)
        self.popen.wait(timeout=10)
        self.killed_at_ns = t
        return t

    def terminate(self, timeout=8.0):
        if not self.alive():
            return self.popen.returncode
        os.kill(self.popen.pid, signal.SIGTERM)
        try:
            return self.popen.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.kill(self.popen.pid, signal.SIGKILL)
            self.popen.wait(timeout=10)
            return None


class Node:
    """One capture node: its namespace, address, options and every incarnation (process)."""

    def __init__(self, lab, index, node_id, cameras, offset_ms=0.0, drift_ppm=0.0):
        self.lab, self.index, self.id = lab, index, node_id
        self.ns = "%sn%d" % (lab.prefix, index)
        self.veth = "%sv%d" % (lab.prefix, index)
        self.addr = "%s.%d" % (lab.subnet, 10 + index)
        self.cameras = cameras  # [(camera = rig camera name, phase ms)]
        self.camera_options = {}  # camera -> extra sim DeviceOptions (fault keys)
        self.extra_cameras = []   # further [[cameras]] tables (dicts), e.g. a GigE camera
        self.reserve_mib = 16
        self.offset_ms, self.drift_ppm = offset_ms, drift_ppm
        self.output_root = os.path.join(lab.work, "nodes", node_id)
        self.incarnations = []  # [{"proc", "truth_dir", "started_ns", "offset_ms", "drift_ppm"}]
        self.extra_args = []
        # The node's clock-step test hook ([session] clock_step_file): step_clock() writes it.
        self.clock_step_file = os.path.join(lab.work, "%s.clockstep" % node_id)

    @property
    def proc(self):
        return self.incarnations[-1]["proc"] if self.incarnations else None

    def write_config(self, k):
        """The node config of incarnation k: [node], [recording], [session], [[cameras]]."""
        truth = os.path.join(self.lab.work, "truth", "%s.%d" % (self.id, k))
        os.makedirs(truth, exist_ok=True)
        cfg = os.path.join(self.lab.work, "%s.%d.toml" % (self.id, k))
        lines = ['[node]', 'name = "%s"' % self.id, 'output_root = "%s"' % self.output_root,
                 'reserve_mib = %d' % self.reserve_mib,
                 '[recording]', 'ffv1_threads = 1', 'sync_interval = "500ms"',
                 '[session]', 'server = "%s"' % self.lab.server_addr, 'server_port = 7700',
                 'clock_port = 7701', 'trigger_port = 7702', 'key = "%s"' % self.lab.key,
                 'orphan_timeout = "%dms"' % self.lab.orphan_timeout_ms,
                 'clock_offset = "%dus"' % round(self.offset_ms * 1000),
                 'clock_drift_ppm = %s' % self.drift_ppm, 'truth_dir = "%s"' % truth,
                 'clock_step_file = "%s"' % self.clock_step_file]
        for cam, phase in self.cameras:
            lines += ['[[cameras]]', 'name = "%s"' % cam, 'backend = "sim"', 'device = "%s"' % cam,
                      'pixel_format = "gray"', 'width = 120', 'height = 96', 'fps = 25',
                      'field_order = "progressive"', '[cameras.options]', 'rig = "%s"' % RIG,
                      'motion = "crawl"', 'phase_ns = "%d"' % round(phase * 1e6), 'edge_samples = "1"',
                      'ground_truth_dir = "%s"' % truth]
            lines += ['%s = "%s"' % kv for kv in self.camera_options.get(cam, {}).items()]
        for extra in self.extra_cameras:  # e.g. an aravis camera: {"name", ..., "options": {...}}
            lines.append('[[cameras]]')
            for key, value in extra.items():
                if key != "options":
                    lines.append('%s = %s' % (key, json.dumps(value)))
            lines.append('[cameras.options]')
            lines += ['%s = %s' % (key, json.dumps(str(value))) for key, value in extra.get("options", {}).items()]
        with open(cfg, "w") as f:
            f.write("\n".join(lines) + "\n")
        return cfg, truth

    def start(self, extra_args=None, offset_ms=None):
        """Starts a new incarnation (a fresh process, its own config and truth folder)."""
        if offset_ms is not None:
            self.offset_ms = offset_ms
        k = len(self.incarnations)
        os.makedirs(self.output_root, exist_ok=True)
        cfg, truth = self.write_config(k)
        argv = [self.lab.exe("node"), "session", "--config", cfg] + self.extra_args + (extra_args or [])
        proc = self.lab.spawn("%s.%d" % (self.id, k), self.ns, argv, env=self.lab.node_env)
        self.incarnations.append({"proc": proc, "truth_dir": truth, "config": cfg, "started_ns": now_ns(),
                                  "offset_ms": self.offset_ms, "drift_ppm": self.drift_ppm})
        return proc

    def step_clock(self, ms, timeout=5.0):
        """Steps the running node's clock by `ms` (its clock_step_file hook, applied at the
        node's next 50 ms tick). Returns the true instant (ns) the node took it, or None."""
        tmp = self.clock_step_file + ".tmp"
        with open(tmp, "w") as f:
            f.write("%+d\n" % ms)
        written = now_ns()
        os.rename(tmp, self.clock_step_file)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if not os.path.exists(self.clock_step_file):
                return written
            time.sleep(0.01)
        return None

    def link(self, up):
        run(["ip", "-n", self.ns, "link", "set", self.veth, "up" if up else "down"])

    def log_text(self):
        out = []
        for inc in self.incarnations:
            try:
                out.append(open(inc["proc"].log_path, errors="replace").read())
            except OSError:
                pass
        return "\n".join(out)


class Lab:
    def __init__(self, build, tag="chaos", nodes=3, orphan_timeout_ms=60000, keep=False,
                 stop_ack_timeout_ms=4000, console=False):
        self.build = os.path.abspath(build)
        self.tag = tag
        run_id = os.getpid() % 10000
        self.prefix = "sc%s%d" % (tag[:2], run_id)  # <= 8 chars so veth names fit 15
        self.subnet = "10.%d.%d" % (252 if tag == "chaos" else 253, random.Random(os.getpid()).randrange(1, 250))
        self.work = tempfile.mkdtemp(prefix="swimcap-%s." % tag)
        self.keep = keep
        self.orphan_timeout_ms = orphan_timeout_ms
        self.stop_ack_timeout_ms = stop_ack_timeout_ms
        self.console = console
        self.console_port = 8080
        self.node_env = None  # environment of the node processes (None = ours)
        self.procs, self.namespaces, self.links, self.mounts, self.loops, self.cgroups = [], [], [], [], [], []
        self.key = "hex:" + os.urandom(32).hex()
        self.token = os.urandom(16).hex()
        self.console_token = os.urandom(16).hex()
        self.token_file = os.path.join(self.work, "token")
        with open(self.token_file, "w") as f:
            f.write(self.token)
        self.server_addr = self.subnet + ".1"
        self.server = None
        self.servers = []
        self.node_count = nodes
        self.nodes = []
        self.spy_ns = self.prefix + "spy"
        self.spy_addr = self.subnet + ".50"
        self.server_ns = self.prefix + "srv"
        self.session = "chaos"
        for exe in ("server", "ctl", "node"):
            if not os.access(self.exe(exe), os.X_OK):
                raise LabError("%s not built" % self.exe(exe))

    # ---- build products ------------------------------------------------------------------
    def exe(self, what):
        return {"server": os.path.join(self.build, "server", "swimcap-server"),
                "ctl": os.path.join(self.build, "server", "swimcapctl"),
                "node": os.path.join(self.build, "client", "swimcap-client")}[what]

    # ---- network ---------------------------------------------------------------------------
    def _add_host(self, ns, veth, addr):
        run(["ip", "netns", "add", ns])
        self.namespaces.append(ns)
        run(["ip", "link", "add", veth, "type", "veth", "peer", "name", veth + "p"])
        self.links.append(veth + "p")
        run(["ip", "link", "set", veth + "p", "master", self.bridge])
        run(["ip", "link", "set", veth + "p", "up"])
        run(["ip", "link", "set", veth, "netns", ns])
        run(["ip", "-n", ns, "addr", "add", addr + "/24", "brd", "+", "dev", veth])
        run(["ip", "-n", ns, "link", "set", veth, "up"])
        run(["ip", "-n", ns, "link", "set", "lo", "up"])

    def setup_network(self):
        self.bridge = self.prefix + "br"
        run(["ip", "link", "add", self.bridge, "type", "bridge"])
        self.links.append(self.bridge)
        run(["ip", "link", "set", self.bridge, "up"])
        self._add_host(self.server_ns, self.prefix + "v0", self.server_addr)
        self._add_host(self.spy_ns, self.prefix + "vs", self.spy_addr)

    def add_node(self, node_id, cameras, offset_ms=0.0, drift_ppm=0.0):
        n = Node(self, len(self.nodes) + 1, node_id, cameras, offset_ms, drift_ppm)
        self._add_host(n.ns, n.veth, n.addr)
        self.nodes.append(n)
        return n

    def node(self, node_id):
        return next(n for n in self.nodes if n.id == node_id)

    # ---- processes ---------------------------------------------------------------------------
    def spawn(self, name, ns, argv, env=None):
        log_path = os.path.join(self.work, name + ".log")
        log = open(log_path, "ab")
        cmd = (["ip", "netns", "exec", ns] if ns else []) + argv
        p = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                             env=env)
        log.close()
        proc = Proc(name, p, log_path)
        self.procs.append(proc)
        return proc

    def in_ns(self, ns, argv, **kw):
        return run(["ip", "netns", "exec", ns] + argv, **kw)

    def start_server(self, first_take=None):
        args = [self.exe("server"), "--session", self.session,
                "--node-output-root", os.path.join(self.work, "nodes", "_server_default"),
                "--log-dir", os.path.join(self.work, "server"), "--bind", self.server_addr,
                "--node-port", "7700", "--clock-port", "7701", "--control-port", "7703",
                "--trigger-target", self.subnet + ".255:7702", "--key", self.key,
                "--token-file", self.token_file, "--stop-ack-timeout-ms", str(self.stop_ack_timeout_ms)]
        if self.console:
            args += ["--console-listen", "%s:%d" % (self.server_addr, self.console_port)]
        self.server = self.spawn("server.%d" % len(self.servers), self.server_ns, args)
        self.servers.append(self.server)
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            if self.ctl_json("status", check=False) is not None:
                return self.server
            if not self.server.alive():
                break
            time.sleep(0.1)
        raise LabError("server did not come up: " + open(self.server.log_path, errors="replace").read()[-800:])

    def ctl(self, *args, check=True, timeout=30):
        return self.in_ns(self.server_ns, [self.exe("ctl"), "--port", "7703", "--token-file", self.token_file]
                          + list(args), check=check, timeout=timeout)

    def ctl_json(self, *args, check=True, timeout=30):
        r = self.ctl(*args, "--json", check=check, timeout=timeout) if args[0] == "status" else \
            self.ctl(*args, check=check, timeout=timeout)
        if r.returncode != 0:
            return None
        try:
            return json.loads(r.stdout)
        except ValueError:
            if check:
                raise LabError("ctl %s: not JSON: %s" % (args, r.stdout[:300]))
            return None

    def wait_synced(self, count, timeout=30):
        deadline = time.monotonic() + timeout
        n = 0
        while time.monotonic() < deadline:
            st = self.ctl_json("status", check=False)
            if st:
                n = sum(1 for x in st.get("nodes", []) if x.get("connected") and x.get("clock_synced"))
                if n >= count:
                    return st
            time.sleep(0.2)
        raise LabError("only %d of %d nodes connected and synced after %d s" % (n, count, timeout))

    def wait_connected(self, node_id, timeout=20):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            st = self.ctl_json("status", check=False)
            if st and any(x.get("node") == node_id or x.get("id") == node_id or x.get("node_id") == node_id
                          for x in st.get("nodes", []) if x.get("connected") and x.get("clock_synced")):
                return True
            time.sleep(0.2)
        return False

    def start_take(self, name):
        """ctl start; returns its JSON (t0_ns, take, name, ...) and the take folder name."""
        out = self.ctl_json("start", name)
        folder = "%s_%s" % (out["take"], out["name"])
        return out, folder

    def stop_take(self):
        r = self.ctl("stop", check=False, timeout=60)
        try:
            return json.loads(r.stdout) if r.returncode == 0 else None
        except ValueError:
            return None

    def take_dir(self, node, folder):
        return os.path.join(node.output_root, self.session, folder)

    # ---- faults on storage ------------------------------------------------------------------------
    def mount_tmpfs(self, path, size_mib):
        os.makedirs(path, exist_ok=True)
        run(["mount", "-t", "tmpfs", "-o", "size=%dm,mode=0755" % size_mib, "swimcap-chaos", path])
        self.mounts.append(path)

    def mount_loop_ext4(self, path, size_mib):
        """An ext4 file system on a loop device (for blkio throttling); returns 'major:minor'."""
        img = os.path.join(self.work, os.path.basename(path.rstrip("/")) + ".img")
        with open(img, "wb") as f:
            f.truncate(size_mib << 20)
        dev = run(["losetup", "-f", "--show", img]).stdout.strip()
        self.loops.append(dev)
        run(["mkfs.ext4", "-q", "-F", dev])
        os.makedirs(path, exist_ok=True)
        run(["mount", dev, path])
        self.mounts.append(path)
        return run(["lsblk", "-dno", "MAJ:MIN", dev]).stdout.strip()

    def blkio_cgroup(self, name):
        root = "/sys/fs/cgroup/blkio"
        if not os.path.exists(os.path.join(root, "blkio.throttle.write_bps_device")):
            raise LabError("no cgroup v1 blkio throttling here (%s)" % root)
        path = os.path.join(root, "%s-%s" % (self.prefix, name))
        os.makedirs(path, exist_ok=True)
        self.cgroups.append(path)
        return path

    # ---- teardown -------------------------------------------------------------------------------
    def close(self):
        for p in self.procs:
            if p.alive():
                try:
                    os.kill(p.pid, signal.SIGTERM)
                except ProcessLookupError:
                    pass
        deadline = time.monotonic() + 3
        for p in self.procs:
            try:
                p.popen.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                os.kill(p.pid, signal.SIGKILL)
                p.popen.wait(timeout=10)
        for cg in reversed(self.cgroups):
            # Our processes are gone; a cgroup without tasks can be removed.
            for _ in range(20):
                try:
                    os.rmdir(cg)
                    break
                except OSError:
                    time.sleep(0.1)
        for m in reversed(self.mounts):
            subprocess.run(["umount", "-l", m], capture_output=True)
        for d in self.loops:
            subprocess.run(["losetup", "-d", d], capture_output=True)
        for ns in self.namespaces:
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)
        for l in self.links:
            subprocess.run(["ip", "link", "del", l], capture_output=True)
        if self.keep:
            print("kept %s" % self.work)
        else:
            shutil.rmtree(self.work, ignore_errors=True)


def install_signal_teardown(labs):
    """SIGTERM/SIGINT (ctest timeout, Ctrl-C) still tear every open lab down."""
    def handler(signum, frame):
        for lab in list(labs):
            try:
                lab.close()
            except Exception as e:  # noqa: BLE001 - best effort on the way out
                print("teardown: %s" % e, file=sys.stderr)
        sys.exit(128 + signum)
    signal.signal(signal.SIGTERM, handler)
    signal.signal(signal.SIGINT, handler)

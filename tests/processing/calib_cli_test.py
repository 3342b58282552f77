#!/usr/bin/env python3
"""Cross-process test of `swimcap-process calib`: runs the real binary on real and
independently made inputs and checks its outputs with independent readers.

1. intrinsics on OpenCV's sample photos (opencv-doc), then on a video ffmpeg made of the
   same photos: both agree with the sample's own left_intrinsics.yml.
2. extrinsics on a 6-camera pool rig whose observations this script projects itself
   (pure-Python pinhole + Brown, not the C++ code): the Pose2Sim TOML export, read with
   Python's tomllib, gives back the true poses; the error tables are written as CSV.
3. underwater on observations through a flat port traced here with Snell's law: the
   flat-port model beats Lavest's on the reconstruction table.
4. bad input: exit code 1 and a message naming the file and line.
Usage: calib_cli_test.py <swimcap-process>
"""
import csv
import math
import os
import random
import re
import shutil
import subprocess
import sys
import tempfile
import tomllib

BIN = sys.argv[1]
DATA = "/usr/share/doc/opencv-doc/examples/data"
failures = []


def check(cond, what):
    print(("ok   " if cond else "FAIL ") + what)
    if not cond:
        failures.append(what)


def run(*args, expect=0):
    p = subprocess.run([BIN, "calib", *args], capture_output=True, text=True, timeout=120)
    if p.returncode != expect:
        print(p.stdout[-3000:], p.stderr[-3000:])
    check(p.returncode == expect, f"exit {expect}: calib {' '.join(args[:1])} ... ({p.returncode})")
    return p


def read_sample_matrix():
    text = open(os.path.join(DATA, "left_intrinsics.yml")).read()
    block = text[text.index("camera_matrix"):]
    data = block[block.index("[") + 1:block.index("]")]
    k = [float(v) for v in data.replace("\n", " ").split(",")]
    return k[0], k[4], k[2], k[5]


def printed_intrinsics(stdout):
    m = re.search(r"fx ([\d.]+) fy ([\d.]+) cx ([\d.]+) cy ([\d.]+)", stdout)
    rms = float(re.search(r"reprojection RMS ([\d.]+) px", stdout).group(1))
    return tuple(float(v) for v in m.groups()), rms


# ---- Rodrigues, projection and a pool rig in plain Python ---------------------------
def rodrigues(r):
    theta = math.sqrt(sum(v * v for v in r))
    if theta < 1e-15:
        return [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
    k = [v / theta for v in r]
    c, s = math.cos(theta), math.sin(theta)
    kx, ky, kz = k
    return [[c + kx * kx * (1 - c), kx * ky * (1 - c) - kz * s, kx * kz * (1 - c) + ky * s],
            [ky * kx * (1 - c) + kz * s, c + ky * ky * (1 - c), ky * kz * (1 - c) - kx * s],
            [kz * kx * (1 - c) - ky * s, kz * ky * (1 - c) + kx * s, c + kz * kz * (1 - c)]]


def matvec(m, v):
    return [sum(m[i][j] * v[j] for j in range(3)) for i in range(3)]


def look_at(centre, target):
    z = [t - c for t, c in zip(target, centre)]
    n = math.sqrt(sum(v * v for v in z)); z = [v / n for v in z]
    x = [z[1] * 1 - z[2] * 0, z[2] * 0 - z[0] * 1, 0.0]  # z x (0,0,1)
    n = math.sqrt(sum(v * v for v in x)); x = [v / n for v in x]
    y = [z[1] * x[2] - z[2] * x[1], z[2] * x[0] - z[0] * x[2], z[0] * x[1] - z[1] * x[0]]
    rot = [x, y, z]  # rows: cam_from_world
    t = [-v for v in matvec(rot, centre)]
    return rot, t


K = dict(fx=560.0, fy=565.0, cx=363.5, cy=284.0, k1=-0.24, k2=0.07, p1=0.0008, p2=-0.0005, k3=0.0)


def distort(x, y):
    r2 = x * x + y * y
    radial = 1 + K["k1"] * r2 + K["k2"] * r2 * r2 + K["k3"] * r2 ** 3
    return (x * radial + 2 * K["p1"] * x * y + K["p2"] * (r2 + 2 * x * x),
            y * radial + K["p1"] * (r2 + 2 * y * y) + 2 * K["p2"] * x * y)


def to_pixel(x, y):
    xd, yd = distort(x, y)
    return K["fx"] * xd + K["cx"], K["fy"] * yd + K["cy"]


def project(rot, t, p):
    q = [a + b for a, b in zip(matvec(rot, p), t)]
    return to_pixel(q[0] / q[2], q[1] / q[2])


def project_flat_port(rot, t, p, d, th, ng, nw):
    """Snell's law through a flat port, solved by bisection on the in-air angle."""
    q = [a + b for a, b in zip(matvec(rot, p), t)]
    rho = math.hypot(q[0], q[1])
    tan = lambda s: s / math.sqrt(1 - s * s)
    f = lambda s: d * tan(s) + th * tan(s / ng) + (q[2] - d - th) * tan(s / nw) - rho
    lo, hi = 0.0, 1 - 1e-15
    for _ in range(200):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if f(mid) < 0 else (lo, mid)
    r_air = tan((lo + hi) / 2)
    return to_pixel(q[0] / rho * r_air, q[1] / rho * r_air)


TARGET = [0.0, 0.0, -0.75]
CENTRES = [(-1.2, -2.6, -0.6), (1.2, -2.6, -0.9), (3.0, 0.1, -0.7), (1.1, 2.6, -0.6), (-1.3, 2.6, -0.8),
           (-3.0, -0.2, -0.75)]
POSES = {f"uw{i + 1}": look_at(c, TARGET) for i, c in enumerate(CENTRES)}
lo, hi = (-0.985, -0.485, -1.4), (0.985, 0.485, -0.1)
POINTS = {}
for i in range(8):
    POINTS[f"P{i + 1:02d}"] = (hi[0] if i & 1 else lo[0], hi[1] if i & 2 else lo[1], hi[2] if i & 4 else lo[2])
POINTS.update({"P09": (-0.4, 0.2, -0.4), "P10": (0.5, -0.25, -1.1), "P11": (0.1, 0.3, -0.8), "P12": (-0.7, -0.3, -1.2)})


def write_intrinsics_rig(path, names):
    with open(path, "w") as f:
        f.write("%YAML:1.0\n---\nrig_format_version: 1\ncameras:\n")
        for n in names:
            f.write(f"  - name: {n}\n    image_width: 720\n    image_height: 576\n"
                    f"    camera_matrix: !!opencv-matrix\n      rows: 3\n      cols: 3\n      dt: d\n"
                    f"      data: [ {K['fx']}, 0., {K['cx']}, 0., {K['fy']}, {K['cy']}, 0., 0., 1. ]\n"
                    f"    distortion_coefficients: !!opencv-matrix\n      rows: 1\n      cols: 5\n      dt: d\n"
                    f"      data: [ {K['k1']}, {K['k2']}, {K['p1']}, {K['p2']}, {K['k3']} ]\n"
                    f"    cam_from_world_rotation: !!opencv-matrix\n      rows: 3\n      cols: 3\n      dt: d\n"
                    f"      data: [ 1., 0., 0., 0., 1., 0., 0., 0., 1. ]\n"
                    f"    cam_from_world_translation: !!opencv-matrix\n      rows: 3\n      cols: 1\n      dt: d\n"
                    f"      data: [ 0., 0., 0. ]\n")


def write_inputs(tmp, projector, sigma, seed):
    rng = random.Random(seed)
    with open(os.path.join(tmp, "points.csv"), "w") as f:
        f.write("name,x,y,z\n" + "".join(f"{n},{p[0]},{p[1]},{p[2]}\n" for n, p in POINTS.items()))
    with open(os.path.join(tmp, "observations.csv"), "w") as f:
        f.write("camera,point,u,v\n")
        for cam, (rot, t) in POSES.items():
            for n, p in POINTS.items():
                u, v = projector(rot, t, p)
                f.write(f"{cam},{n},{u + rng.gauss(0, sigma):.6f},{v + rng.gauss(0, sigma):.6f}\n")


def main():
    tmp = tempfile.mkdtemp(prefix="swimcap_calib_cli_")
    try:
        # ---- 1. intrinsics on real photos, as images and as a video ----------------
        if not os.path.exists(os.path.join(DATA, "left01.jpg")):
            print("SKIP: opencv-doc sample photos missing (apt-get install opencv-doc): intrinsics part skipped")
        else:
            fx, fy, cx, cy = read_sample_matrix()
            out = os.path.join(tmp, "left.yaml")
            p = run("intrinsics", "--input", os.path.join(DATA, "left[0-9]*.jpg"), "--board", "9x6",
                    "--square-size", "0.025", "--camera-name", "left", "--output", out,
                    "--errors-csv", os.path.join(tmp, "views.csv"))
            (gfx, gfy, gcx, gcy), rms = printed_intrinsics(p.stdout)
            check(abs(gfx - fx) < 0.015 * fx and abs(gfy - fy) < 0.015 * fy, f"images: fx {gfx} fy {gfy} vs sample {fx}")
            check(abs(gcx - cx) < 0.015 * cx and abs(gcy - cy) < 0.015 * cy, f"images: cx {gcx} cy {gcy} vs {cx} {cy}")
            check(rms < 0.5, f"images: reprojection RMS {rms} < 0.5 px")
            check("camera_matrix" in open(out).read() and "cameras:" in open(out).read(), "YAML has matrix and rig")
            rows = list(csv.DictReader(open(os.path.join(tmp, "views.csv"))))
            check(len(rows) == 13, f"per-view error CSV has 13 views ({len(rows)})")
            # A video made by ffmpeg (an independent writer): each photo held for 3 frames.
            if shutil.which("ffmpeg"):
                video = os.path.join(tmp, "board.mkv")
                subprocess.run(["ffmpeg", "-loglevel", "error", "-y", "-framerate", "1", "-pattern_type", "glob",
                                "-i", os.path.join(DATA, "left[0-9]*.jpg"), "-r", "3", "-c:v", "ffv1",
                                "-pix_fmt", "gray", video], check=True, timeout=120)
                p = run("intrinsics", "--input", video, "--board", "9x6", "--output", os.path.join(tmp, "v.yaml"))
                (vfx, vfy, _, _), vrms = printed_intrinsics(p.stdout)
                used = int(re.search(r"\((\d+) used", p.stdout).group(1))
                check(abs(vfx - fx) < 0.015 * fx and abs(vfy - fy) < 0.015 * fy, f"video: fx {vfx} fy {vfy} vs {fx}")
                check(vrms < 0.5, f"video: RMS {vrms} < 0.5 px")
                check(used <= 13, f"video: duplicate frames were skipped ({used} views used of 39 frames)")
            else:
                print("SKIP: ffmpeg missing: video part skipped")

        # ---- 2. extrinsics -> rig + Pose2Sim TOML --------------------------------------
        write_intrinsics_rig(os.path.join(tmp, "intrinsics.yaml"), POSES.keys())
        write_inputs(tmp, project, 0.5, 1)
        p = run("extrinsics", "--intrinsics", os.path.join(tmp, "intrinsics.yaml"), "--points",
                os.path.join(tmp, "points.csv"), "--observations", os.path.join(tmp, "observations.csv"),
                "--output", os.path.join(tmp, "rig.yaml"), "--toml", os.path.join(tmp, "Calib.toml"))
        print(p.stdout)
        calib = tomllib.load(open(os.path.join(tmp, "Calib.toml"), "rb"))
        cams = [v for k, v in calib.items() if k.startswith("cam_")]
        check(len(cams) == 6, "TOML has 6 [cam_NN] sections")
        for cam in cams:
            rot, t = POSES[cam["name"]]
            r = rodrigues(cam["rotation"])
            centre = [-sum(r[j][i] * cam["translation"][j] for j in range(3)) for i in range(3)]
            true_centre = [-sum(rot[j][i] * t[j] for j in range(3)) for i in range(3)]
            err = math.dist(centre, true_centre) * 1000
            check(err < 30, f"{cam['name']}: camera centre within 30 mm of truth ({err:.1f} mm)")
            check(cam["size"] == [720.0, 576.0] and cam["matrix"][0][0] == K["fx"], f"{cam['name']}: size, matrix")
        table = list(csv.DictReader(open(os.path.join(tmp, "rig_reconstruction_errors.csv"))))
        check(table[-1]["point"] == "RMS" and len(table) == 13, "reconstruction CSV: 12 points + RMS row")
        check(0.1 < float(table[-1]["error_mm"]) < 3.0, f"3D RMS {table[-1]['error_mm']} mm in (0.1, 3)")
        cams_csv = list(csv.DictReader(open(os.path.join(tmp, "rig_camera_errors.csv"))))
        check(len(cams_csv) == 6 and all(float(r["rms_px"]) < 1.0 for r in cams_csv), "camera CSV: 6 rows < 1 px")
        # export-toml of the written rig equals the --toml export
        run("export-toml", "--rig", os.path.join(tmp, "rig.yaml"), "--output", os.path.join(tmp, "again.toml"))
        again = tomllib.load(open(os.path.join(tmp, "again.toml"), "rb"))
        check(again["cam_03"]["rotation"] == calib["cam_03"]["rotation"], "export-toml matches --toml")

        # ---- 3. underwater: flat port vs Lavest ------------------------------------
        port = dict(d=0.03, th=0.012, ng=1.49, nw=1.333)
        write_inputs(tmp, lambda r, t, p: project_flat_port(r, t, p, port["d"], port["th"], port["ng"], port["nw"]),
                     0.3, 2)
        p = run("underwater", "--intrinsics", os.path.join(tmp, "intrinsics.yaml"), "--port-distance", "0.03",
                "--glass-thickness", "0.012", "--glass-index", "1.49", "--fit-depth-min", "1.5", "--fit-depth-max",
                "4.5", "--points", os.path.join(tmp, "points.csv"), "--observations",
                os.path.join(tmp, "observations.csv"), "--output-lavest", os.path.join(tmp, "uw_a.yaml"),
                "--output-flatport", os.path.join(tmp, "uw_b.yaml"))
        print(p.stdout[p.stdout.find("3D reconstruction error by model"):])
        rms = {}
        for model in ("lavest", "flatport", "raytrace"):
            rows = list(csv.DictReader(open(os.path.join(tmp, f"uw_b_{model}_reconstruction_errors.csv"))))
            rms[model] = float(rows[-1]["error_mm"])
        check(rms["flatport"] < 0.5 * rms["lavest"], f"flat port {rms['flatport']} mm < half of Lavest {rms['lavest']} mm")
        check(rms["raytrace"] < 2.0, f"ray tracer {rms['raytrace']} mm < 2 mm")

        # ---- the simulator's committed reference rig exports too ----------------------
        pool6 = os.path.join(os.environ.get("SWIMCAP_SOURCE_DIR", "."), "deploy", "rigs", "pool6.yaml")
        if os.path.exists(pool6):
            run("export-toml", "--rig", pool6, "--output", os.path.join(tmp, "pool6.toml"))
            pool = tomllib.load(open(os.path.join(tmp, "pool6.toml"), "rb"))
            names = [v["name"] for k, v in pool.items() if k.startswith("cam_")]
            check(len(names) == 6 and "lat-1" in names, f"deploy/rigs/pool6.yaml exports 6 cameras ({names})")
        else:
            print("SKIP: deploy/rigs/pool6.yaml not found (SWIMCAP_SOURCE_DIR unset?)")

        # ---- 4. bad input ----------------------------------------------------------
        p = run("intrinsics", "--input", os.path.join(tmp, "missing"), "--output", os.path.join(tmp, "x.yaml"), expect=1)
        check("missing: image folder does not exist" in p.stderr, "missing folder named: " + p.stderr.strip())
        with open(os.path.join(tmp, "bad_obs.csv"), "w") as f:
            f.write("camera,point,u,v\nuw1,P01,10,20\nuw1,P02,ten,20\n")
        p = run("extrinsics", "--intrinsics", os.path.join(tmp, "intrinsics.yaml"), "--points",
                os.path.join(tmp, "points.csv"), "--observations", os.path.join(tmp, "bad_obs.csv"),
                "--output", os.path.join(tmp, "r.yaml"), expect=1)
        check("bad_obs.csv: line 3: column 'u': expected a number, got 'ten'" in p.stderr, "malformed line: " + p.stderr.strip())
        with open(os.path.join(tmp, "other_obs.csv"), "w") as f:
            f.write("left,P01,10,20\n")
        p = run("extrinsics", "--intrinsics", os.path.join(tmp, "intrinsics.yaml"), "--points",
                os.path.join(tmp, "points.csv"), "--observations", os.path.join(tmp, "other_obs.csv"),
                "--output", os.path.join(tmp, "r.yaml"), expect=1)
        check("camera 'left' is not in the intrinsics" in p.stderr, "mismatched camera: " + p.stderr.strip())
        p = run("intrinsics", "--input", DATA, "--board", "9", "--output", os.path.join(tmp, "x.yaml"), expect=1)
        check("option board" in p.stderr, "bad --board named: " + p.stderr.strip())
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"{len(failures)} failure(s)")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())

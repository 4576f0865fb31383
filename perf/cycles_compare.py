#!/usr/bin/env python3
"""Render time at equal error: this project's renderer against Blender's Cycles, one after the other.

    python3 perf/cycles_compare.py [SCENE.dae ...] [--cycles-spp 64] [--ref-spp 16384] [--seed 11]
        [--pairs 1] [--max-spp 1024] [--look-from "X Y Z"] [--bin build/pathtracer]
        [--blender blender] [--ours-args "..."] [--cycles-args "..."] [--cycles-adaptive] [--env MAP.exr]

For each scene (default: CBbunny and CBspheres_lambertian), both renderers see the same scene
(perf/cycles_cbspheres.py builds it in Cycles as the file means it), the same camera (the full
view from the box's open side: --look-from 0 0.75 -4.802344 on CBbunny, 0 0.75 4.802344 on
CBspheres_lambertian, --look-at 0 0.75 0 --vfov 37.8493), 480x360, a 1 px box filter,
6 Cycles bounces against our -m 7 (a path of 7 segments), 2 threads. Both are measured against one
Cycles reference of --ref-spp samples (cached in perf/cache/). Cycles renders --cycles-spp samples;
then ours is rendered at the fewest samples per pixel whose relMSE is at most Cycles' (doubling,
then bisection). The times compared are render phase against render phase: Cycles' path-tracing
phase (from its "Sample 0/N" progress line to its "Sample N/N" line: no Blender start-up, scene
sync, BVH build or kernel loading) and our render_seconds (--stats-json: no parse or BVH build).
--cycles-adaptive renders Cycles' runs (not its reference) with its adaptive sampling (Blender's
default threshold 0.01 and automatic minimum), the fair opponent of our --allocate error.
With --pairs K the Cycles run and our run at the found count are repeated K times, one right
after the other, and the ratio of each pair is printed (the machine's speed drifts).
--env lights the scene by an environment map in both (our -e; perf/cycles_cbspheres.py turns it
into Cycles' world in our orientation). --cycles-args passes flags to perf/cycles_cbspheres.py for
every Cycles run and the reference (e.g. "--clamp-indirect 0": Cycles' default clamps indirect
samples at 10, which darkens the caustics this renderer keeps). Default views: CBbunny,
CBspheres_lambertian and CBspheres from the box's open side, bunny_unlit and
bunny_microfacet_cu_unlit from the course's camera of the bunny (../shared/scenes/cs184-obj/bunny.cam).
"""
import argparse
import hashlib
import json
import os
import re
import shlex
import subprocess
import sys
import tempfile

from pfm import read_pfm, relmse

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
# The full view of each box, from its open side (CBbunny's opens toward -z, CBspheres_lambertian's
# toward +z in this renderer's world); --look-from picks another.
LOOK_FROM = {"CBbunny": "0 0.75 -4.802344", "CBspheres_lambertian": "0 0.75 4.802344", "CBspheres": "0 0.75 4.802344",
             "bunny_unlit": "0 1.48774 3.315914", "bunny_microfacet_cu_unlit": "0 1.48774 3.315914"}
LOOK_AT = {"bunny_unlit": "0 0.382435 0", "bunny_microfacet_cu_unlit": "0 0.382435 0"}  # else 0 0.75 0


def view_flags(look_from, look_at="0 0.75 0"):
    """The camera flags both renderers get: --look-from X Y Z --look-at X Y Z --vfov 37.8493."""
    return ["--look-from"] + look_from.split() + ["--look-at"] + look_at.split() + ["--vfov", "37.8493"]


WIDTH, HEIGHT = 480, 360


def cycles(args, scene, view, out, spp, seed, adaptive=False):
    cmd = [args.blender, "-b", "--factory-startup", "--python", os.path.join(HERE, "cycles_cbspheres.py"), "--",
           scene, out, str(spp), str(seed), "--filter", "box", "--bounces", "6"] + view + (["--adaptive"] if adaptive else []) + \
        (["--env", args.env] if args.env else []) + shlex.split(args.cycles_args)
    p = subprocess.run(cmd, capture_output=True, text=True)
    m = re.search(r"cycles: \d+ spp in ([0-9.]+) s", p.stdout)
    # Progress lines "Fra:1 ... | Time:MM:SS.cc | ... | Sample k/N": the path-tracing phase runs
    # from the "Sample 0/N" report (scene sync, BVH and kernels done) to the "Sample N/N" one.
    ticks = {}
    for t_min, t_sec, k in re.findall(r"Time:(\d+):([0-9.]+) .*\| Sample (\d+)/%d\b" % spp, p.stdout):
        ticks.setdefault(int(k), 60 * int(t_min) + float(t_sec))
    if p.returncode != 0 or not m or not os.path.exists(out) or 0 not in ticks or spp not in ticks:
        sys.exit(f"blender failed on {scene} (exit {p.returncode}):\n{p.stdout[-3000:]}\n{p.stderr[-3000:]}")
    return float(m.group(1)), ticks[spp] - ticks[0]


def ours(args, scene, view, out, spp, seed):
    stats = out + ".json"
    cmd = [args.bin, "-t", "2", "-r", str(WIDTH), str(HEIGHT), "-s", str(spp), "-m", "7", "--filter", "box", "--seed", str(seed),
           "--hdr", out, "--stats-json", stats, "-f", out + ".png"] + view + (["-e", args.env] if args.env else []) + \
        shlex.split(args.ours_args) + [scene]
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        sys.exit(f"{args.bin} failed on {scene} (exit {p.returncode}):\n{p.stderr[-3000:]}")
    with open(stats) as f:
        return json.load(f)["render_seconds"]


def reference(args, scene, view):
    env = open(args.env, "rb").read() if args.env else b""
    key = hashlib.sha256(open(scene, "rb").read() + open(os.path.join(HERE, "cycles_cbspheres.py"), "rb").read() + env +
                         repr((view, args.ref_spp, "box", 6, WIDTH, HEIGHT, args.cycles_args)).encode()).hexdigest()[:16]
    path = os.path.join(HERE, "cache", f"cycles_ref_{key}.pfm")
    if not os.path.exists(path):
        os.makedirs(os.path.dirname(path), exist_ok=True)
        print(f"  rendering the Cycles reference ({args.ref_spp} spp) into {path} ...", flush=True)
        tmp = path + ".tmp.pfm"
        total, trace = cycles(args, scene, view, tmp, args.ref_spp, 1)
        os.replace(tmp, path)
        print(f"  reference: {total:.1f} s", flush=True)
    return read_pfm(path)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scenes", nargs="*")
    ap.add_argument("--cycles-spp", type=int, default=64)
    ap.add_argument("--ref-spp", type=int, default=16384)
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--pairs", type=int, default=1)
    ap.add_argument("--max-spp", type=int, default=1024)
    ap.add_argument("--bin", default=os.path.join(ROOT, "build", "pathtracer"))
    ap.add_argument("--blender", default="blender")
    ap.add_argument("--look-from", default="", help="camera position 'X Y Z' (default: the scene's full view)")
    ap.add_argument("--ours-args", default="", help="extra flags for our renderer (e.g. --allocate error)")
    ap.add_argument("--cycles-adaptive", action="store_true", help="Cycles' runs with its adaptive sampling (not the reference)")
    ap.add_argument("--cycles-args", default="", help="extra flags for perf/cycles_cbspheres.py (e.g. --clamp-indirect 0)")
    ap.add_argument("--env", default="", help="environment map for both renderers (our -e)")
    args = ap.parse_args()
    scenes = args.scenes or [os.path.join(ROOT, "..", "shared", "scenes", "cs184", "sky", f) for f in ("CBbunny.dae", "CBspheres_lambertian.dae")]
    tmp_dir = tempfile.TemporaryDirectory(prefix="cycles_compare_")  # removed at exit
    tmp = tmp_dir.name
    print(f"{WIDTH}x{HEIGHT}, box filter, Cycles 6 bounces / ours -m 7, 2 threads; Cycles {args.cycles_spp} spp, reference Cycles {args.ref_spp} spp")
    print(f"ours: {args.bin} {args.ours_args}".rstrip() + (f", environment {args.env}" if args.env else ""))
    if args.cycles_args:
        print(f"Cycles: {args.cycles_args}")
    if args.cycles_adaptive:
        print("Cycles: adaptive sampling on")
    for scene in scenes:
        name = os.path.splitext(os.path.basename(scene))[0]
        look_from = args.look_from or LOOK_FROM.get(name)
        if not look_from:
            sys.exit(f"{scene}: no default view; give --look-from X Y Z")
        view = view_flags(look_from, LOOK_AT.get(name, "0 0.75 0"))
        print(f"\n== {name} (--look-from {look_from})", flush=True)
        ref = reference(args, scene, view)
        cyc = os.path.join(tmp, "cycles.pfm")
        total, trace = cycles(args, scene, view, cyc, args.cycles_spp, args.seed, args.cycles_adaptive)
        target = relmse(read_pfm(cyc), ref)
        print(f"Cycles {args.cycles_spp} spp: relMSE {target:.3e}, path tracing {trace:.3f} s (render call {total:.3f} s)", flush=True)
        out = os.path.join(tmp, "ours.pfm")
        tried = {}

        def err(spp):
            if spp not in tried:
                secs = ours(args, scene, view, out, spp, args.seed)
                tried[spp] = (relmse(read_pfm(out), ref), secs)
                print(f"  ours {spp:4d} spp: relMSE {tried[spp][0]:.3e}, render {secs:.3f} s", flush=True)
            return tried[spp][0]

        lo, hi = 0, 1  # err(lo) > target (lo = 0: none tried), err(hi) <= target
        while err(hi) > target:
            lo, hi = hi, hi * 2
            if hi > args.max_spp:
                sys.exit(f"ours did not reach relMSE {target:.3e} within {args.max_spp} spp")
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if err(mid) <= target:
                hi = mid
            else:
                lo = mid
        e, secs = tried[hi]
        print(f"ours at equal error: {hi} spp, relMSE {e:.3e}, render {secs:.3f} s -> {secs / trace:.3f}x Cycles' path-tracing time")
        for k in range(1, args.pairs):
            total, trace = cycles(args, scene, view, cyc, args.cycles_spp, args.seed + k, args.cycles_adaptive)
            ce = relmse(read_pfm(cyc), ref)
            secs = ours(args, scene, view, out, hi, args.seed + k)
            oe = relmse(read_pfm(out), ref)
            print(f"pair {k + 1}: Cycles {trace:.3f} s relMSE {ce:.3e}; ours {secs:.3f} s relMSE {oe:.3e}; ratio {secs / trace:.3f}", flush=True)


main()

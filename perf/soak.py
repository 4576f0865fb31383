#!/usr/bin/env python3
"""Soak: a progressive render with checkpoints, its memory over time, and every checkpoint resumed.

One render of --seconds (default 600) at --size (default 1920 1080) with --time and
--checkpoint-every (default 5). While it runs, the peak resident set (VmHWM) is read from /proc,
and each checkpoint it writes is kept as a hard link (the renderer replaces the file by a rename,
so a link is a snapshot that costs no copy). Afterwards every kept checkpoint is resumed for about
one more pass (--time a second past the rendering it holds). The resumed image must match an
uninterrupted render of the same samples per pixel. The comparison is byte for byte, over a cell
of --cell pixels in the middle (-p: the same pixels, with the same samples in the same order, as
in the whole image).

Prints a summary and writes it to OUT/soak.json. Exits 1 when a checkpoint does not give the
uninterrupted bytes, when the peak RSS grows by more than --max-rss-growth after --rss-at, or
when a run fails. perf/README.md has the figures; ctest runs a short version (soak_short).
"""
import argparse
import json
import os
import re
import subprocess
import sys
import threading
import time


def vm_hwm_kib(pid):
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1])
    except OSError:
        return None
    return None


def pfm_cell(path, x0, y0, w, h):
    """The bytes of the cell [x0, x0 + w) x [y0, y0 + h) of a PFM (rows bottom to top)."""
    with open(path, "rb") as f:
        data = f.read()
    head = data.split(b"\n", 3)
    width, height = map(int, head[1].split())
    body = data[len(head[0]) + len(head[1]) + len(head[2]) + 3:]
    out = bytearray()
    for y in range(y0, y0 + h):
        row = height - 1 - y
        at = (row * width + x0) * 12
        out += body[at:at + w * 12]
    return bytes(out)


def run(cmd, **kw):
    return subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, **kw)


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pathtracer", default=os.path.join(here, "..", "build", "pathtracer"))
    ap.add_argument("--scene", default=os.path.join(here, "..", "..", "shared", "scenes", "cs184", "sky", "CBbunny.dae"))
    ap.add_argument("--size", type=int, nargs=2, default=[1920, 1080], metavar=("W", "H"))
    ap.add_argument("--seconds", type=float, default=600)
    ap.add_argument("--every", type=float, default=5, help="--checkpoint-every")
    ap.add_argument("--depth", type=int, default=5, help="-m")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--flags", default="--look-from 0 0.7 -3.4 --look-at 0 0.7 0 --vfov 38",
                    help="more flags for every run (default: CBbunny's box filling a 16:9 frame)")
    ap.add_argument("--cell", type=int, default=64, help="side of the compared cell")
    ap.add_argument("--rss-at", type=float, default=60, help="seconds at which the first peak RSS is recorded")
    ap.add_argument("--max-rss-growth", type=float, default=0.10,
                    help="fail when the last peak RSS exceeds the first by more than this fraction (0: no check)")
    ap.add_argument("--out", default="soak-out")
    a = ap.parse_args()

    os.makedirs(a.out, exist_ok=True)
    ck = os.path.join(a.out, "ck.bin")
    kept = os.path.join(a.out, "kept")
    os.makedirs(kept, exist_ok=True)
    for f in os.listdir(kept):
        os.remove(os.path.join(kept, f))
    if os.path.exists(ck):
        os.remove(ck)
    w, h = a.size
    common = [a.pathtracer, "-t", str(a.threads), "-r", str(w), str(h), "-m", str(a.depth), "--no-progress"] + a.flags.split()
    soak = common + ["--time", str(a.seconds), "--checkpoint", ck, "--checkpoint-every", str(a.every),
                     "-f", os.path.join(a.out, "soak.png"), a.scene]
    print("soak:", " ".join(soak), flush=True)
    t0 = time.monotonic()
    log = open(os.path.join(a.out, "soak.log"), "w")
    proc = subprocess.Popen(soak, stdout=log, stderr=subprocess.STDOUT)
    rss = {"first": None, "first_at": None, "last": None, "last_at": None}
    seen = set()
    snapshots = []  # (seconds since start, path)

    def watch():
        while proc.poll() is None:
            t = time.monotonic() - t0
            v = vm_hwm_kib(proc.pid)
            if v is not None:
                if rss["first"] is None and t >= a.rss_at:
                    rss["first"], rss["first_at"] = v, t
                rss["last"], rss["last_at"] = v, t
            try:
                st = os.stat(ck)
                if st.st_ino not in seen:
                    seen.add(st.st_ino)
                    p = os.path.join(kept, f"ck{len(snapshots):04d}.bin")
                    os.link(ck, p)
                    snapshots.append((t, p))
            except OSError:
                pass  # not written yet, or replaced between stat and link: the next look sees it
            time.sleep(0.05)

    watcher = threading.Thread(target=watch)
    watcher.start()
    proc.wait()
    watcher.join()
    log.close()
    wall = time.monotonic() - t0
    if proc.returncode != 0:
        print(f"soak render failed with {proc.returncode}; see {a.out}/soak.log")
        return 1
    # The final checkpoint, written as the render ended, may land after the last look.
    st = os.stat(ck)
    if st.st_ino not in seen:
        p = os.path.join(kept, f"ck{len(snapshots):04d}.bin")
        os.link(ck, p)
        snapshots.append((wall, p))
    text = open(os.path.join(a.out, "soak.log")).read()
    spp_final = int(re.search(r"Progressive: (\d+) samples per pixel", text).group(1))
    print(f"soak: {wall:.1f} s, {spp_final} spp, {len(snapshots)} checkpoints kept; "
          f"peak RSS {rss['first']} KiB at {rss['first_at'] or 0:.0f} s, {rss['last']} KiB at {rss['last_at'] or 0:.0f} s", flush=True)

    # Each checkpoint, resumed about one pass further, against the uninterrupted render of the
    # samples it reached.
    cx, cy = max(0, w // 2 - a.cell // 2), max(0, h // 2 - a.cell // 2)
    cw, ch = min(a.cell, w - cx), min(a.cell, h - cy)
    bad = []
    refs = {}
    out = os.path.join(a.out, "resumed.pfm")
    for i, (t, p) in enumerate(snapshots):
        # The snapshot was seen t seconds after the soak began, so it holds at most t seconds of
        # rendering: a budget of t + 1 renders about one more pass from it.
        r = run(common + ["--time", f"{t + 1.0:.3f}", "--resume", p, "--hdr", out, "-f", os.path.join(a.out, "resumed.png"), a.scene])
        held = re.search(r"Resuming from .*: (\d+(?:\.\d+)?) s of rendering done", r.stdout)
        reached = re.search(r"Progressive: (\d+) samples per pixel", r.stdout)
        if r.returncode != 0 or not held or not reached:
            print(r.stdout)
            bad.append((p, "the resumed run failed"))
            continue
        spp = int(reached.group(1))
        if spp not in refs:
            ref = os.path.join(a.out, f"ref{spp}.pfm")
            rr = run(common + ["-s", str(spp), "-p", str(cx), str(cy), str(cw), str(ch), "--hdr", ref,
                               "-f", os.path.join(a.out, "ref.png"), a.scene])
            if rr.returncode != 0:
                print(rr.stdout)
                return 1
            refs[spp] = pfm_cell(ref, cx, cy, cw, ch)
            os.remove(ref)
        same = pfm_cell(out, cx, cy, cw, ch) == refs[spp]
        print(f"checkpoint {i:3d} seen at {t:6.1f} s ({float(held.group(1)):.1f} s of rendering): resumed to {spp} spp, "
              f"{'the uninterrupted bytes' if same else 'DIFFERS'}", flush=True)
        if not same:
            bad.append((p, f"differs at {spp} spp"))
    summary = {
        "command": soak, "seconds": wall, "spp": spp_final, "checkpoints": len(snapshots),
        "peak_rss_kib_first": rss["first"], "peak_rss_first_at_s": rss["first_at"],
        "peak_rss_kib_last": rss["last"], "peak_rss_last_at_s": rss["last_at"],
        "resumed_same_bytes": len(snapshots) - len(bad), "failed": [f"{p}: {why}" for p, why in bad],
    }
    with open(os.path.join(a.out, "soak.json"), "w") as f:
        json.dump(summary, f, indent=2)
    print(json.dumps({k: v for k, v in summary.items() if k != "command"}))
    if a.max_rss_growth > 0 and rss["first"] and rss["last"] > rss["first"] * (1 + a.max_rss_growth):
        print(f"peak RSS grew from {rss['first']} KiB to {rss['last']} KiB, more than {a.max_rss_growth:.0%}")
        return 1
    if not snapshots or bad:
        return 1
    for _, p in snapshots:
        os.remove(p)
    return 0



if __name__ == "__main__":
    sys.exit(main())

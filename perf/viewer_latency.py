#!/usr/bin/env python3
"""The live viewer's responsiveness: how soon a change stops the pass in progress, how often frames come.

Starts `pathtracer --serve 127.0.0.1:0` on a render long enough not to finish (default CBbunny at
640x480, -m 5, -s 4096), then:
- frames: counts the frames the state reports over --watch seconds of rendering (frames per second);
- cancellation: --changes times, a view change (POST /api/view, a small orbit step) half a second
  after the last; the state's cancel_ms, the time from the request to the pass's stop, is read
  after each. Prints the median and the largest, and the frame rate.
"""
import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import time
import urllib.request


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pathtracer", default=os.path.join(here, "..", "build", "pathtracer"))
    ap.add_argument("--scene", default=os.path.join(here, "..", "..", "shared", "scenes", "cs184", "sky", "CBbunny.dae"))
    ap.add_argument("--flags", default="-t 2 -r 640 480 -m 5 -s 4096")
    ap.add_argument("--changes", type=int, default=20)
    ap.add_argument("--watch", type=float, default=5.0)
    a = ap.parse_args()
    p = subprocess.Popen([a.pathtracer, "--serve", "127.0.0.1:0"] + a.flags.split() + [a.scene], stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT, text=True)
    url = None
    for line in p.stdout:
        m = re.search(r"Serving on (http://\S+)", line)
        if m:
            url = m.group(1)
            break
    if not url:
        print("no Serving line")
        return 1
    base, token = url.split("/?token=")

    def state():
        with urllib.request.urlopen(f"{base}/api/state?token={token}") as r:
            return json.load(r)

    def view(v):
        req = urllib.request.Request(f"{base}/api/view?token={token}", data=json.dumps({"view": v}).encode(), method="POST",
                                     headers={"Content-Type": "application/json"})
        with urllib.request.urlopen(req) as r:
            return json.load(r)

    try:
        time.sleep(1.0)
        f0, t0 = state()["frame"], time.monotonic()
        time.sleep(a.watch)
        s = state()
        fps = (s["frame"] - f0) / (time.monotonic() - t0)
        v = s["view"]
        lat = []
        for i in range(a.changes):
            v = dict(v)
            v["look_from"] = [v["look_from"][0] + 0.01 * (1 if i % 2 else -1), v["look_from"][1], v["look_from"][2]]
            view(v)
            time.sleep(0.5)
            lat.append(state()["cancel_ms"])
        print(f"frames: {fps:.1f} per second while rendering ({a.flags})")
        print(f"cancellation over {len(lat)} changes: median {statistics.median(lat):.1f} ms, largest {max(lat):.1f} ms")
    finally:
        p.terminate()
        p.wait()
    return 0


if __name__ == "__main__":
    sys.exit(main())

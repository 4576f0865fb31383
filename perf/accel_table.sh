#!/usr/bin/env bash
# The seed's BVH experiment as one table: cow, building and CBbunny rendered with no BVH, the object
# median split, the centroid-mean split and SAH (--accel none|median|mean|sah), with BVH build and
# render seconds, tree depth, nodes and intersection tests per ray, and the time per ray over
# SAH's, from the stats JSON. 2 threads, 480x360, direct light only (-m 1); 1 sample per pixel
# without a tree, 16 with one (so that the render outlasts the timer's noise). Run from the
# repository root after `make build`: bash perf/accel_table.sh
set -euo pipefail
S=../shared/scenes/cs184
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
echo "| scene | --accel | -s | build (s) | render (s) | Mrays/s | depth | nodes / ray | tests / ray | time per ray over SAH's |"
echo "|---|---|---|---|---|---|---|---|---|---|"
for scene in meshedit/cow.dae keenan/building.dae sky/CBbunny.dae; do
  sah=""
  for a in sah median mean none; do
    spp=16
    [ "$a" = none ] && spp=1
    build/pathtracer --quiet -t 2 -r 480 360 -s $spp -m 1 --accel "$a" -f "$tmp/x.png" --stats-json "$tmp/$a.json" "$S/$scene"
  done
  for a in none median mean sah; do
    python3 - "$tmp/$a.json" "$tmp/sah.json" "$scene" "$a" <<'PY'
import json, sys
j, s = json.load(open(sys.argv[1])), json.load(open(sys.argv[2]))
none = sys.argv[4] == "none"  # its tree only holds the packs the sweep reads
per_ray = lambda x: x["render_seconds"] / x["rays"]
print("| %s | %s | %d | %s | %.3f | %.2f | %s | %.1f | %.1f | %.1fx |" % (sys.argv[3], sys.argv[4], j["spp"],
      "-" if none else "%.4f" % j["build_seconds"], j["render_seconds"], j["mrays_per_second"],
      "-" if none else str(j["bvh"]["depth"]), j["nodes_per_ray"], j["tests_per_ray"], per_ray(j) / per_ray(s)))
PY
  done
done

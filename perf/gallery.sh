#!/usr/bin/env bash
# Renders the 23 CS184 scenes with the commands docs/gallery.md lists (800x600, the course's
# frame, 2 threads) into docs/gallery/NAME.jpg, and writes docs/gallery.md with each command and
# the render time the stats JSON reports. Run from the repository root after `make build`:
#   bash perf/gallery.sh            (about a minute on the project's 2-core machine)
set -euo pipefail
S=../shared/scenes/cs184
E=../shared/envmaps
OUT=docs/gallery
mkdir -p "$OUT"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

# name | scene | flags (after -t 2 -r 800 600)
scenes=(
  "CBempty|sky/CBempty.dae|-s 64 -l 4 -m 5"
  "CBspheres_lambertian|sky/CBspheres_lambertian.dae|-s 64 -l 4 -m 5"
  "CBspheres|sky/CBspheres.dae|-s 64 -l 4 -m 8"
  "CBspheres_tex|sky/CBspheres_tex.dae|-s 64 -l 4 -m 8"
  "CBspheres_refract|sky/CBspheres_refract.dae|-s 64 -l 4 -m 8"
  "CBspheres_microfacet_al_ag|sky/CBspheres_microfacet_al_ag.dae|-s 64 -l 4 -m 5"
  "CBgems|sky/CBgems.dae|-s 64 -l 4 -m 8"
  "CBcoil|sky/CBcoil.dae|-s 64 -l 4 -m 5"
  "CBbunny|sky/CBbunny.dae|-s 64 -l 4 -m 5"
  "CBbunny_microfacet_cu|sky/CBbunny_microfacet_cu.dae|-s 64 -l 4 -m 5"
  "bunny|sky/bunny.dae|-s 64 -l 4 -m 5"
  "bunny_unlit|sky/bunny_unlit.dae|-s 64 -l 4 -m 5 -e $E/sunrise.exr"
  "bunny_microfacet_cu|sky/bunny_microfacet_cu.dae|-s 64 -l 4 -m 5"
  "bunny_microfacet_cu_unlit|sky/bunny_microfacet_cu_unlit.dae|-s 64 -l 4 -m 5 -e $E/courtyard.exr"
  "cube|simple/cube.dae|-s 64 -m 5"
  "plane|simple/plane.dae|-s 64 -m 5"
  "banana|keenan/banana.dae|-s 32 -l 4 -m 4"
  "building|keenan/building.dae|-s 32 -l 4 -m 4"
  "cow|meshedit/cow.dae|-s 16 -m 3"
  "teapot|meshedit/teapot.dae|-s 16 -m 3"
  "beetle|meshedit/beetle.dae|-s 16 -m 3"
  "peter|meshedit/peter.dae|-s 16 -m 3"
  "maxplanck|meshedit/maxplanck.dae|-s 16 -m 3"
)

rows=""
total=0
for entry in "${scenes[@]}"; do
  IFS='|' read -r name scene flags <<<"$entry"
  # shellcheck disable=SC2086
  build/pathtracer --quiet -t 2 -r 800 600 $flags -f "$OUT/$name.jpg" --stats-json "$tmp/$name.json" "$S/$scene"
  secs=$(python3 -c 'import json,sys; j=json.load(open(sys.argv[1])); print("%.1f" % (j["build_seconds"] + j["render_seconds"]))' "$tmp/$name.json")
  mrays=$(python3 -c 'import json,sys; print("%.1f" % json.load(open(sys.argv[1]))["mrays_per_second"])' "$tmp/$name.json")
  total=$(python3 -c "print('%.1f' % ($total + $secs))")
  echo "$name: $secs s"
  rows+="| ![$name](gallery/$name.jpg) | \`$scene\`<br>\`build/pathtracer -t 2 -r 800 600 $flags -f $name.jpg ../shared/scenes/cs184/$scene\`<br>$secs s (BVH build and render), $mrays Mrays/s |"$'\n'
done

cpu=$(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ *//')
commit=$(git rev-parse --short HEAD)
# The sections after the table (the BVH figures) are written by hand: kept as they are.
sed -n '/^## /,$p' docs/gallery.md >"$tmp/after.md" 2>/dev/null || true
{
  echo "# Gallery: the 23 CS184 scenes"
  echo
  echo "Each scene of \`../shared/scenes/cs184/\` rendered by the command under it, at the course's"
  echo "800x600 frame on 2 threads of a $cpu, commit $commit. The times are the"
  echo "stats JSON's BVH build plus render seconds (loading excluded); $total s for all 23. The two unlit"
  echo "scenes have no light of their own: \`-e\` lights them with a map from \`../shared/envmaps/\`."
  echo "Images are JPEG (quality 90) of the sRGB tone map. Regenerate with \`bash perf/gallery.sh\`."
  echo
  echo "| image | scene, command, time |"
  echo "|---|---|"
  printf '%s' "$rows"
  if [ -s "$tmp/after.md" ]; then
    echo
    cat "$tmp/after.md"
  fi
} >docs/gallery.md
echo "wrote docs/gallery.md ($total s of rendering)"

#!/usr/bin/env bash
# MPI scaling and checkpoint overhead on one machine (loopback), medians of REPS runs:
#   - parallel efficiency: `mpirun -np 2 pathtracer-mpi -t 1` against `pathtracer -t 2` on CBbunny
#     480x360, 64 spp, -m 5 (the render seconds of the stats JSON; efficiency = t_one / t_mpi, as
#     both use the machine's 2 cores);
#   - bytes rank 0 gave to reductions and broadcasts for the image;
#   - checkpoint overhead: `--checkpoint` at the default 60 s interval, and every second, against
#     none.
# Run from the repository root after `make build`: bash perf/bench_mpi.sh [REPS]
set -euo pipefail
REPS=${1:-3}
SCENE=../shared/scenes/cs184/sky/CBbunny.dae
FLAGS="--quiet -r 480 360 -s 64 -l 1 -m 5"
MPIRUN="mpirun --allow-run-as-root --oversubscribe --mca btl_vader_single_copy_mechanism none"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
field() { python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))[sys.argv[2]])' "$1" "$2"; }
median() { python3 -c 'import statistics,sys; print("%.3f" % statistics.median(float(x) for x in sys.argv[1:]))' "$@"; }
one=() mpi=() ck=() ck1=() bytes=0
for r in $(seq "$REPS"); do
  build/pathtracer -t 2 $FLAGS -f "$tmp/a.png" --stats-json "$tmp/one.json" $SCENE
  one+=("$(field "$tmp/one.json" render_seconds)")
  $MPIRUN -np 2 build/pathtracer-mpi -t 1 $FLAGS -f "$tmp/b.png" --stats-json "$tmp/mpi.json" $SCENE
  mpi+=("$(field "$tmp/mpi.json" render_seconds)")
  bytes=$(field "$tmp/mpi.json" rank0_bytes_exchanged)
  cmp -s "$tmp/a.png" "$tmp/b.png" || { echo "bench_mpi: the MPI image differs from the single process's" >&2; exit 1; }
  build/pathtracer -t 2 $FLAGS -f "$tmp/c.png" --checkpoint "$tmp/ck.bin" --stats-json "$tmp/ck.json" $SCENE
  ck+=("$(field "$tmp/ck.json" render_seconds)")
  cmp -s "$tmp/a.png" "$tmp/c.png" || { echo "bench_mpi: the checkpointed image differs" >&2; exit 1; }
  build/pathtracer -t 2 $FLAGS -f "$tmp/d.png" --checkpoint "$tmp/ck1.bin" --checkpoint-every 1 --stats-json "$tmp/ck1.json" $SCENE
  ck1+=("$(field "$tmp/ck1.json" render_seconds)")
  cmp -s "$tmp/a.png" "$tmp/d.png" || { echo "bench_mpi: the checkpointed image differs" >&2; exit 1; }
done
t1=$(median "${one[@]}") t2=$(median "${mpi[@]}") t3=$(median "${ck[@]}") t4=$(median "${ck1[@]}")
echo "one process -t 2:        ${one[*]} s, median $t1 s"
echo "mpirun -np 2 -t 1:       ${mpi[*]} s, median $t2 s"
echo "parallel efficiency:     $(python3 -c "print('%.3f' % ($t1 / $t2))")"
echo "bytes exchanged (rank 0): $bytes ($(python3 -c "print('%.2f' % ($bytes / (480 * 360)))") per pixel)"
echo "--checkpoint (60 s):     ${ck[*]} s, median $t3 s, overhead $(python3 -c "print('%.2f%%' % (100 * ($t3 / $t1 - 1)))")"
echo "--checkpoint-every 1:    ${ck1[*]} s, median $t4 s, overhead $(python3 -c "print('%.2f%%' % (100 * ($t4 / $t1 - 1)))")"
echo "checkpoint file:         $(stat -c %s "$tmp/ck1.bin") bytes"

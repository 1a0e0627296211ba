#!/usr/bin/env bash
# The coupled plate impact (examples/coupled_plate_impact) on 1 and on 2 MPI ranks, in one script:
#   bench/coupled_ranks.sh [repeats]      (bench "coupled_ranks"; default 3 repeats)
# Runs alternate (1 rank, 2 ranks, ...). Reports the median wall and time-stepping times and
# their ratio (1 rank / 2 ranks), rank 0's phases (PD forces, FE forces, tie, consistency
# correction; run.json), and the damage region's broken bonds and damaged fraction of both (the
# runs fracture, so they may part by round-off growing through the bond breaking; the V11
# tests mpi.v11_coupled_* hold the histories to 1e-10 on shorter runs). No snapshots are
# written. Needs build/shard (scripts/build); SHARD=... for another binary, MPIEXEC=... for
# another launcher (as root: --allow-run-as-root --oversubscribe are added).
set -euo pipefail
repeats=${1:-3}
root=$(cd "$(dirname "$0")/.." && pwd)
shard=${SHARD:-$root/build/shard}
mpiexec=${MPIEXEC:-mpiexec}
input=$root/examples/coupled_plate_impact/coupled_plate_impact.prm
for f in "$input" "$shard"; do
  [ -e "$f" ] || { echo "coupled_ranks.sh: missing $f (scripts/build)" >&2; exit 2; }
done
command -v "$mpiexec" > /dev/null || { echo "coupled_ranks.sh: no $mpiexec (scripts/install-deps)" >&2; exit 2; }
flags=""; [ "$(id -u)" = 0 ] && flags="--allow-run-as-root --oversubscribe"
work=$(mktemp -d /tmp/shard_bench_ranks.XXXXXX)
trap 'rm -rf "$work"' EXIT
for n in 1 2; do
  cp "$input" "$work/r$n.prm"
  "$root/scripts/set-key" "$work/r$n.prm" "Output/write vtu=false" "Output/folder=$work/r${n}_out"
done

# shellcheck source=bench/common.sh
. "$root/bench/common.sh"
: > "$work/loads"
for n in 1 2; do : > "$work/r${n}_wall"; : > "$work/r${n}_loop"; done
for r in $(seq "$repeats"); do
  for n in 1 2; do
    echo "load $(cut -d' ' -f1 /proc/loadavg) before the $n-rank run $r" >> "$work/loads"
    t0=$(now)
    # shellcheck disable=SC2086
    "$mpiexec" $flags -np $n "$shard" run "$work/r$n.prm" > "$work/r$n.log" 2>&1 || { cat "$work/r$n.log" >&2; exit 1; }
    t1=$(now)
    calc "$t1 - $t0" >> "$work/r${n}_wall"
    json "$work/r${n}_out/run.json" time_stepping >> "$work/r${n}_loop"
  done
done
printf 'bench coupled_ranks: %s repeat(s) each, alternating\n' "$repeats"
for n in 1 2; do
  j=$work/r${n}_out/run.json
  printf '  %s rank(s): %s particles, %s dofs, %s steps: wall %.2f s, time stepping %.2f s (medians)\n' "$n" \
    "$(json "$j" particles)" "$(json "$j" dofs)" "$(json "$j" steps)" "$(median < "$work/r${n}_wall")" "$(median < "$work/r${n}_loop")"
  printf '    phases of rank 0 (s): PD forces %.2f, FE forces %.2f, tie %.2f, consistency correction %.2f\n' \
    "$(json "$j" pd_forces)" "$(json "$j" fe_forces)" "$(json "$j" tie)" "$(json "$j" consistency_correction)"
  printf '    damage region: %s broken bonds, damaged fraction %.5f\n' \
    "$(last_col "$work/r${n}_out/history.csv" region_broken_bonds)" "$(last_col "$work/r${n}_out/history.csv" region_damaged_fraction)"
done
w1=$(median < "$work/r1_wall"); w2=$(median < "$work/r2_wall")
l1=$(median < "$work/r1_loop"); l2=$(median < "$work/r2_loop")
printf '  speed-up 2 ranks / 1 rank: wall %.2f, time stepping %.2f\n' "$(calc "$w1 / $w2")" "$(calc "$l1 / $l2")"
for n in 1 2; do printf '  runs (s) %s rank(s): %s\n' "$n" "$(paste -sd' ' "$work/r${n}_wall")"; done
sed 's/^/  /' "$work/loads"

#!/usr/bin/env bash
# The coupled plate impact (examples/coupled_plate_impact: FE far field, PD core of 10 mm radius)
# against the same impact all-PD (bench/inputs/hybrid_vs_pd_all_pd.prm: the same plate, lattice,
# projectile, materials and damage region), one rank each, in one script:
#   bench/hybrid_vs_pd.sh [repeats]      (bench "hybrid_vs_pd"; default 1 repeat: the all-PD run is long)
# Two hybrids: the example (core radius 10 mm = the damage region, elements refined to dx over
# the particles' region) and the same on the unrefined 1 mm mesh (tied particles following
# elements of twice their spacing). Runs alternate (hybrid, hybrid coarse, all-PD, ...). Reports the median
# wall and time-stepping times, their ratios (all-PD / hybrid; target >= 4), the broken bonds and
# the damaged fraction of the damage region (r <= 10 mm) at the end (history columns region_*;
# target: the hybrid within 5 % of the all-PD run), and the hybrids' phases (PD forces, FE
# forces, tie, consistency correction; run.json). No snapshots are written. Needs build/shard
# (scripts/build); SHARD=... for another binary.
set -euo pipefail
repeats=${1:-1}
root=$(cd "$(dirname "$0")/.." && pwd)
shard=${SHARD:-$root/build/shard}
hybrid_in=$root/examples/coupled_plate_impact/coupled_plate_impact.prm
pd_in=$root/bench/inputs/hybrid_vs_pd_all_pd.prm
for f in "$hybrid_in" "$pd_in" "$shard"; do
  [ -e "$f" ] || { echo "hybrid_vs_pd.sh: missing $f (scripts/build)" >&2; exit 2; }
done
work=$(mktemp -d /tmp/shard_bench_hybrid.XXXXXX)
trap 'rm -rf "$work"' EXIT
models="hybrid coarse pd"
for m in $models; do
  src=$hybrid_in; [ $m = pd ] && src=$pd_in
  cp "$src" "$work/$m.prm"
  if [ $m = coarse ]; then
    sed -i 's/^  set local refinements = 1$/  set local refinements = 0/' "$work/$m.prm"
    grep -q '^  set local refinements = 0$' "$work/$m.prm" || { echo "hybrid_vs_pd.sh: refinement key not found" >&2; exit 2; }
  fi
  "$root/scripts/set-key" "$work/$m.prm" "Output/write vtu=false" "Output/folder=$work/${m}_out"
done

# shellcheck source=bench/common.sh
. "$root/bench/common.sh"
# shellcheck disable=SC2086 # the model names are words
run_alternating "$shard" "$work" "$repeats" $models
pw=$(median < "$work/pd_wall"); pl=$(median < "$work/pd_loop")
pb=$(last_col "$work/pd_out/history.csv" region_broken_bonds)
pdf=$(last_col "$work/pd_out/history.csv" region_damaged_fraction)
printf 'bench hybrid_vs_pd: %s repeat(s) each, alternating, one rank each\n' "$repeats"
printf '  all-PD    %s particles: wall %.2f s, time stepping %.2f s, %s steps; damage region: %s broken bonds, damaged fraction %.5f\n' \
  "$(json "$work/pd_out/run.json" particles)" "$pw" "$pl" "$(json "$work/pd_out/run.json" steps)" "$pb" "$pdf"
for m in hybrid coarse; do
  hw=$(median < "$work/${m}_wall"); hl=$(median < "$work/${m}_loop"); hj=$work/${m}_out/run.json
  hb=$(last_col "$work/${m}_out/history.csv" region_broken_bonds)
  hd=$(last_col "$work/${m}_out/history.csv" region_damaged_fraction)
  label="0.5 mm elements at the core"; [ $m = coarse ] && label="1 mm elements"
  printf '  hybrid (%s) %s particles, %s dofs: wall %.2f s, time stepping %.2f s, %s steps\n' "$label" "$(json "$hj" particles)" "$(json "$hj" dofs)" "$hw" "$hl" "$(json "$hj" steps)"
  printf '    speed-up all-PD / hybrid: wall %.2f, time stepping %.2f (target >= 4)\n' "$(calc "$pw / $hw")" "$(calc "$pl / $hl")"
  printf '    damage region broken bonds %s (%+.2f %%), damaged fraction %.5f (%+.2f %%) (targets 5 %%)\n' "$hb" "$(calc "100 * ($hb / $pb - 1)")" "$hd" "$(calc "100 * ($hd / $pdf - 1)")"
  printf '    phases (s): PD forces %.2f, FE forces %.2f, tie %.2f, consistency correction %.2f\n' \
    "$(json "$hj" pd_forces)" "$(json "$hj" fe_forces)" "$(json "$hj" tie)" "$(json "$hj" consistency_correction)"
done
for m in $models; do printf '  runs (s) %s: %s\n' "$m" "$(paste -sd' ' "$work/${m}_wall")"; done
sed 's/^/  /' "$work/loads"

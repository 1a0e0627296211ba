#!/usr/bin/env bash
# The coupled plate impact (examples/coupled_plate_impact: FE far field, PD core of 10 mm radius)
# against the same impact all-PD (bench/inputs/hybrid_vs_pd_all_pd.prm: the same plate, lattice,
# projectile, materials and damage region), one rank each, in one script:
#   bench/hybrid_vs_pd.sh [repeats]      (bench "hybrid_vs_pd"; default 1 repeat: the all-PD run is long)
# Runs alternate (hybrid, all-PD, ...). Reports the median wall and time-stepping times, their
# ratio (all-PD / hybrid; target >= 4), the broken bonds and the damaged fraction of the core
# region at the end (history columns region_*; target: the hybrid within 5 % of the all-PD run),
# and the hybrid's phases (PD forces, FE forces, tie, consistency correction; run.json). No
# snapshots are written. Needs build/shard (scripts/build); SHARD=... for another binary.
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
for m in hybrid pd; do
  src=$hybrid_in; [ $m = pd ] && src=$pd_in
  cp "$src" "$work/$m.prm"
  cat >> "$work/$m.prm" <<PRM
subsection Output
  set write vtu = false
  set folder    = $work/${m}_out
end
PRM
done

now() { date +%s.%N; }
calc() { awk "BEGIN { print $1 }"; }
median() { sort -g | awk '{a[NR]=$1} END {print (NR%2 ? a[(NR+1)/2] : (a[NR/2]+a[NR/2+1])/2)}'; }
json() { sed -n "s/.*\"$2\": \([0-9.e+-]*\).*/\1/p" "$1" | head -1; }
# The last history row's value of a column.
last_col() { awk -F, -v c="$2" 'NR == 1 {for (i = 1; i <= NF; ++i) if ($i == c) k = i; next} {v = $k} END {print v}' "$1"; }
for m in hybrid pd; do : > "$work/${m}_wall"; : > "$work/${m}_loop"; done
: > "$work/loads"
for r in $(seq "$repeats"); do
  for m in hybrid pd; do
    echo "load $(cut -d' ' -f1 /proc/loadavg) before the $m run $r" >> "$work/loads"
    t0=$(now); "$shard" run "$work/$m.prm" > "$work/$m.log" 2>&1 || { cat "$work/$m.log" >&2; exit 1; }; t1=$(now)
    calc "$t1 - $t0" >> "$work/${m}_wall"
    json "$work/${m}_out/run.json" time_stepping >> "$work/${m}_loop"
  done
done
hw=$(median < "$work/hybrid_wall"); hl=$(median < "$work/hybrid_loop")
pw=$(median < "$work/pd_wall"); pl=$(median < "$work/pd_loop")
hb=$(last_col "$work/hybrid_out/history.csv" region_broken_bonds); pb=$(last_col "$work/pd_out/history.csv" region_broken_bonds)
hd=$(last_col "$work/hybrid_out/history.csv" region_damaged_fraction); pdf=$(last_col "$work/pd_out/history.csv" region_damaged_fraction)
hj=$work/hybrid_out/run.json
printf 'bench hybrid_vs_pd: %s repeat(s) each, alternating, one rank each\n' "$repeats"
printf '  hybrid  %s particles, %s dofs: wall %.2f s, time stepping %.2f s, %s steps\n' "$(json "$hj" particles)" "$(json "$hj" dofs)" "$hw" "$hl" "$(json "$hj" steps)"
printf '  all-PD  %s particles: wall %.2f s, time stepping %.2f s, %s steps\n' "$(json "$work/pd_out/run.json" particles)" "$pw" "$pl" "$(json "$work/pd_out/run.json" steps)"
printf '  speed-up all-PD / hybrid: wall %.2f, time stepping %.2f (target >= 4)\n' "$(calc "$pw / $hw")" "$(calc "$pl / $hl")"
printf '  core broken bonds: hybrid %s, all-PD %s (%+.2f %%)\n' "$hb" "$pb" "$(calc "100 * ($hb / $pb - 1)")"
printf '  core damaged fraction: hybrid %.5f, all-PD %.5f (%+.2f %%)\n' "$hd" "$pdf" "$(calc "100 * ($hd / $pdf - 1)")"
printf '  hybrid phases (s): PD forces %.2f, FE forces %.2f, tie %.2f, consistency correction %.2f\n' \
  "$(json "$hj" pd_forces)" "$(json "$hj" fe_forces)" "$(json "$hj" tie)" "$(json "$hj" consistency_correction)"
printf '  runs (s): hybrid wall %s; all-PD wall %s\n' "$(paste -sd' ' "$work/hybrid_wall")" "$(paste -sd' ' "$work/pd_wall")"
sed 's/^/  /' "$work/loads"

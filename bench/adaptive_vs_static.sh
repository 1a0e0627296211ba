#!/usr/bin/env bash
# Growth of the core (issue 15) on the coupled plate impact (examples/coupled_plate_impact), one rank
# each, in one script:
#   bench/adaptive_vs_static.sh [repeats]      (bench "adaptive_vs_static"; default 1 repeat)
# Three runs of the same plate, lattice, projectile and materials:
#   adaptive  the core starts as a cylinder of 6 mm radius under the projectile (its PD cells hold
#             the contact: 3 mm, the projectile's radius is 2.5 mm) and grows (Coupling/adaptivity
#             = true, a check every 10 steps, the default criteria and margin);
#   static    the example: a static core of 10 mm radius, the damage region (chosen after the fact);
#   pd        all-PD (bench/inputs/hybrid_vs_pd_all_pd.prm, as bench/hybrid_vs_pd.sh).
# Runs alternate (adaptive, static, pd, ...). Reports the median wall and time-stepping times, the
# ratios adaptive / static (target <= 0.5 against a static core large enough for all damage) and
# adaptive / all-PD (target <= 0.15), the broken bonds and damaged fraction of the damage region
# (r <= 10 mm; history columns region_*) side by side, and the adaptive run's growth (run.json).
# No snapshots are written. Needs build/shard (scripts/build); SHARD=... for another binary.
set -euo pipefail
repeats=${1:-1}
root=$(cd "$(dirname "$0")/.." && pwd)
shard=${SHARD:-$root/build/shard}
static_in=$root/examples/coupled_plate_impact/coupled_plate_impact.prm
pd_in=$root/bench/inputs/hybrid_vs_pd_all_pd.prm
# shellcheck source=bench/common.sh
. "$root/bench/common.sh"
need adaptive_vs_static.sh "$static_in" "$pd_in" "$shard"
work=$(mktemp -d /tmp/shard_bench_adaptive.XXXXXX)
trap 'rm -rf "$work"' EXIT
models="adaptive static pd"
for m in $models; do
  src=$static_in; [ $m = pd ] && src=$pd_in
  cp "$src" "$work/$m.prm"
  if [ $m = adaptive ]; then
    "$root/scripts/set-key" "$work/$m.prm" "Coupling/radius=0.006" "Coupling/adaptivity=true" "Coupling/adaptivity interval=10"
  fi
  "$root/scripts/set-key" "$work/$m.prm" "Output/write vtu=false" "Output/folder=$work/${m}_out"
done

# shellcheck disable=SC2086 # the model names are words
run_alternating "$shard" "$work" "$repeats" $models
printf 'bench adaptive_vs_static: %s repeat(s) each, alternating, one rank each\n' "$repeats"
for m in $models; do
  w=$(median < "$work/${m}_wall"); l=$(median < "$work/${m}_loop"); j=$work/${m}_out/run.json
  eval "${m}_w=$w; ${m}_l=$l"
  dofs=""; [ $m != pd ] && dofs=", $(json "$j" dofs) dofs"
  printf '  %-8s %s particles%s: wall %.2f s, time stepping %.2f s, %s steps; damage region: %s broken bonds, damaged fraction %.5f\n' \
    "$m" "$(json "$j" particles)" "$dofs" "$w" "$l" "$(json "$j" steps)" \
    "$(last_col "$work/${m}_out/history.csv" region_broken_bonds)" "$(last_col "$work/${m}_out/history.csv" region_damaged_fraction)"
done
# shellcheck disable=SC2154 # set by the eval above
printf '  adaptive / static: wall %.3f, time stepping %.3f (target <= 0.5 against a core large enough for all damage)\n' \
  "$(calc "$adaptive_w / $static_w")" "$(calc "$adaptive_l / $static_l")"
# shellcheck disable=SC2154
printf '  adaptive / all-PD: wall %.3f, time stepping %.3f (target <= 0.15)\n' "$(calc "$adaptive_w / $pd_w")" "$(calc "$adaptive_l / $pd_l")"
printf '  adaptive growth: %s\n' "$(sed -n 's/.*"growth": \(.*\),$/\1/p' "$work/adaptive_out/run.json")"
printf '  adaptive region.csv (time, PD cells, particles, tied, bonds, dofs):\n'
sed -n '2,$p' "$work/adaptive_out/region.csv" | sed 's/^/    /'
for m in $models; do printf '  runs (s) %s: %s\n' "$m" "$(paste -sd' ' "$work/${m}_wall")"; done
sed 's/^/  /' "$work/loads"

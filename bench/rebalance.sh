#!/usr/bin/env bash
# Rebalancing by cost (issue 14, item 1) on 2 MPI ranks, with and without it, in one script:
#   bench/rebalance.sh [repeats] [ranks]      (default 3 repeats, 2 ranks)
# The deck of mpi.v11_pd_rebalance_ranks (tests/validation/inputs/ranks_pd_rebalance.prm: a sphere
# into a PMB plate beside a PMB sheet one lattice spacing thick, so ranges of equal count have
# unequal costs) on a 0.5 mm lattice (the sheet kept one spacing thick), 150 steps, no snapshots,
# migration on; once with 'rebalance imbalance = 1.05' (checked every 10 steps), once with 0
# (ranges by count), alternating. Reports the median wall and time-stepping times (run.json) and
# their ratio, and the rebalances the log reports (imbalance of the largest rank cost over the
# mean before and after). Needs build/shard (scripts/build); SHARD=... for another binary,
# MPIEXEC=... for another launcher (as root: --allow-run-as-root --oversubscribe are added).
set -euo pipefail
repeats=${1:-3}
ranks=${2:-2}
root=$(cd "$(dirname "$0")/.." && pwd)
shard=${SHARD:-$root/build/shard}
mpiexec=${MPIEXEC:-mpiexec}
input=$root/tests/validation/inputs/ranks_pd_rebalance.prm
# shellcheck source=bench/common.sh
. "$root/bench/common.sh"
need rebalance.sh "$input" "$shard"
need_mpi rebalance.sh "$mpiexec"
flags=$(mpi_flags)
work=$(mktemp -d /tmp/shard_bench_rebalance.XXXXXX)
trap 'rm -rf "$work"' EXIT
for mode in on off; do
  cp "$input" "$work/$mode.prm"
  threshold=1.05; [ "$mode" = off ] && threshold=0
  "$root/scripts/set-key" "$work/$mode.prm" "Output/write vtu=false" "Output/folder=$work/${mode}_out" \
    "Peridynamics/lattice spacing=0.5e-3" "Body sheet/lower corner=0.012, -0.01, -0.0005" \
    "Time/max steps=150" "Peridynamics/rebalance imbalance=$threshold"
done

: > "$work/loads"
for mode in on off; do : > "$work/${mode}_wall"; : > "$work/${mode}_loop"; done
for r in $(seq "$repeats"); do
  for mode in on off; do
    echo "load $(cut -d' ' -f1 /proc/loadavg) before the run with rebalancing $mode, repeat $r" >> "$work/loads"
    t0=$(now)
    # shellcheck disable=SC2086
    "$mpiexec" $flags -np "$ranks" "$shard" run "$work/$mode.prm" > "$work/$mode.log" 2>&1 || { cat "$work/$mode.log" >&2; exit 1; }
    t1=$(now)
    calc "$t1 - $t0" >> "$work/${mode}_wall"
    json "$work/${mode}_out/run.json" time_stepping >> "$work/${mode}_loop"
  done
done
j=$work/on_out/run.json
printf 'bench rebalance: %s ranks, %s particles, %s steps, %s repeat(s) each, alternating\n' "$ranks" \
  "$(json "$j" particles)" "$(json "$j" steps)" "$repeats"
grep '^rebalance ' "$work/on.log" | sed 's/^/  /'
for mode in on off; do
  printf '  rebalancing %-3s: wall %.2f s, time stepping %.2f s (medians); runs (s): %s\n' "$mode" \
    "$(median < "$work/${mode}_wall")" "$(median < "$work/${mode}_loop")" "$(paste -sd' ' "$work/${mode}_wall")"
done
printf '  time stepping with / without rebalancing: %.3f\n' \
  "$(calc "$(median < "$work/on_loop") / $(median < "$work/off_loop")")"
sed 's/^/  /' "$work/loads"

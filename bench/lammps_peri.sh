#!/usr/bin/env bash
# Shard against LAMMPS on LAMMPS's own peridynamic indenter examples, one rank each, in one script:
#   bench/lammps_peri.sh pmb [repeats]   in.peri.pmb vs examples/lammps_indenter (V9)  (bench "lammps_pmb")
#   bench/lammps_peri.sh lps [repeats]   in.peri.lps vs bench/inputs/lammps_lps.prm    (bench "lammps_lps")
# Runs alternate (LAMMPS, Shard, LAMMPS, ...), `repeats` of each (default 3); reports the median
# wall time of each process, the median time-stepping time (LAMMPS "Loop time", Shard run.json
# time_stepping), per step, and the ratios, with the load average before each run. Neither code
# writes snapshots (LAMMPS's examples have no dump; Shard runs with write vtu = false).
# Needs build/shard (scripts/build) and lmp (scripts/install-deps). Set SHARD=... for another binary.
set -euo pipefail
model=${1:?usage: bench/lammps_peri.sh pmb|lps [repeats]}
repeats=${2:-3}
root=$(cd "$(dirname "$0")/.." && pwd)
shard=${SHARD:-$root/build/shard}
examples=/usr/share/lammps/examples/peri
case $model in
  pmb) lammps_in=$examples/in.peri.pmb; shard_in=$root/examples/lammps_indenter/lammps_indenter.prm ;;
  lps) lammps_in=$examples/in.peri.lps; shard_in=$root/bench/inputs/lammps_lps.prm ;;
  *) echo "lammps_peri.sh: expected pmb or lps, got '$model'" >&2; exit 2 ;;
esac
for f in "$lammps_in" "$shard_in" "$shard"; do
  [ -e "$f" ] || { echo "lammps_peri.sh: missing $f (scripts/install-deps, scripts/build)" >&2; exit 2; }
done
command -v lmp > /dev/null || { echo "lammps_peri.sh: lmp not found (scripts/install-deps)" >&2; exit 2; }

work=$(mktemp -d /tmp/shard_bench_lammps.XXXXXX)
trap 'rm -rf "$work"' EXIT
cp "$shard_in" "$work/shard.prm"
"$root/scripts/set-key" "$work/shard.prm" "Output/write vtu=false" "Output/folder=$work/shard_out"

# shellcheck source=bench/common.sh
. "$root/bench/common.sh"
: > "$work/lmp_wall"; : > "$work/lmp_loop"; : > "$work/shard_wall"; : > "$work/shard_loop"; : > "$work/loads"
for r in $(seq "$repeats"); do
  echo "load $(cut -d' ' -f1 /proc/loadavg) before LAMMPS run $r" >> "$work/loads"
  t0=$(now); (cd "$work" && lmp -in "$lammps_in" -log lmp.log -screen none); t1=$(now)
  calc "$t1 - $t0" >> "$work/lmp_wall"
  awk '/^Loop time of/ {print $4}' "$work/lmp.log" >> "$work/lmp_loop"
  lmp_steps=$(awk '/^Loop time of/ {print $9}' "$work/lmp.log")
  echo "load $(cut -d' ' -f1 /proc/loadavg) before Shard run $r" >> "$work/loads"
  t0=$(now); "$shard" run "$work/shard.prm" > "$work/shard.log" 2>&1; t1=$(now)
  calc "$t1 - $t0" >> "$work/shard_wall"
  sed -n 's/.*"time_stepping": \([0-9.e+-]*\).*/\1/p' "$work/shard_out/run.json" >> "$work/shard_loop"
  shard_steps=$(sed -n 's/.*"steps": \([0-9]*\).*/\1/p' "$work/shard_out/run.json")
done
lw=$(median < "$work/lmp_wall"); ll=$(median < "$work/lmp_loop")
sw=$(median < "$work/shard_wall"); sl=$(median < "$work/shard_loop")
printf 'bench lammps_%s: %s repeats each, alternating, one rank each\n' "$model" "$repeats"
printf '  LAMMPS  %s: wall %.3f s, loop %.3f s, %d steps, %.3f ms/step\n' "$(basename "$lammps_in")" "$lw" "$ll" "$lmp_steps" "$(calc "1000 * $ll / $lmp_steps")"
printf '  Shard   %s: wall %.3f s, time stepping %.3f s, %d steps, %.3f ms/step\n' "$(basename "$shard_in")" "$sw" "$sl" "$shard_steps" "$(calc "1000 * $sl / $shard_steps")"
printf '  ratio Shard / LAMMPS: wall %.3f, stepping %.3f, per step %.3f\n' "$(calc "$sw / $lw")" "$(calc "$sl / $ll")" "$(calc "($sl / $shard_steps) / ($ll / $lmp_steps)")"
printf '  runs (s): LAMMPS wall %s; Shard wall %s\n' "$(paste -sd' ' "$work/lmp_wall")" "$(paste -sd' ' "$work/shard_wall")"
sed 's/^/  /' "$work/loads"

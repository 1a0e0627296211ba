# Shell helpers of the bench scripts (sourced): wall clock, arithmetic, medians, a number from
# run.json, the last history row's value of a column.
now() { date +%s.%N; }
calc() { awk "BEGIN { print $1 }"; }
median() { sort -g | awk '{a[NR]=$1} END {print (NR%2 ? a[(NR+1)/2] : (a[NR/2]+a[NR/2+1])/2)}'; }
json() { sed -n "s/.*\"$2\": \([0-9.e+-]*\).*/\1/p" "$1" | head -1; }
last_col() { awk -F, -v c="$2" 'NR == 1 {for (i = 1; i <= NF; ++i) if ($i == c) k = i; next} {v = $k} END {print v}' "$1"; }
# need SCRIPT FILE...: exit 2 naming the first missing file (the binary: scripts/build).
need() { local s=$1; shift; for f in "$@"; do [ -e "$f" ] || { echo "$s: missing $f (scripts/build)" >&2; exit 2; }; done; }
# need_mpi SCRIPT LAUNCHER: exit 2 without the launcher; then mpi_flags gives root's flags.
need_mpi() { command -v "$2" > /dev/null || { echo "$1: no $2 (scripts/install-deps)" >&2; exit 2; }; }
mpi_flags() { [ "$(id -u)" = 0 ] && echo "--allow-run-as-root --oversubscribe" || true; }
# run_alternating SHARD WORK REPEATS MODEL...: run WORK/MODEL.prm for each model in turn, REPEATS
# times, appending the wall seconds to WORK/MODEL_wall and run.json's time_stepping (in
# WORK/MODEL_out) to WORK/MODEL_loop, the load before each run to WORK/loads; a failing run prints
# its log and exits 1.
run_alternating() {
  local shard=$1 work=$2 repeats=$3 r m t0 t1
  shift 3
  for m in "$@"; do : > "$work/${m}_wall"; : > "$work/${m}_loop"; done
  : > "$work/loads"
  for r in $(seq "$repeats"); do
    for m in "$@"; do
      echo "load $(cut -d' ' -f1 /proc/loadavg) before the $m run $r" >> "$work/loads"
      t0=$(now); "$shard" run "$work/$m.prm" > "$work/$m.log" 2>&1 || { cat "$work/$m.log" >&2; exit 1; }; t1=$(now)
      calc "$t1 - $t0" >> "$work/${m}_wall"
      json "$work/${m}_out/run.json" time_stepping >> "$work/${m}_loop"
    done
  done
}

#!/usr/bin/env bash
# End-to-end hardening cases that need more than one command: signals, a file size limit,
# files made by a first run, a file name with a tab (issue 12). Each case prints what it checks
# and exits non-zero on the first failure.
#   hardening.sh SHARD SOURCE_DIR WORK_DIR CASE [MPIEXEC]
set -uo pipefail
shard="$1"; src="$2"; work="$3"; case_name="$4"; mpiexec="${5:-}"
inputs="$src/tests/regression/inputs"
rm -rf "$work"; mkdir -p "$work"; cd "$work" || exit 1

fail() { echo "FAIL ($case_name): $*"; for f in log.txt err.txt; do [ -f "$f" ] && { echo "--- $f"; tail -20 "$f"; }; done; exit 1; }
json_status() { python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["status"])' "$1" 2>/dev/null; }
no_temporaries() {
  local left
  left=$(find "$1" -name '*.tmp.*' -o -name '*.tmp-*' | head -5)
  [ -z "$left" ] || fail "temporary files left: $left"
}
# A run long enough to be interrupted: tiny_box to 100 s (about 6e7 steps), a snapshot every 2e-5 s.
long_deck() {
  sed -e 's/set end time  = 5e-6/set end time  = 100/' -e 's/set folder = out/set folder = out\n  set interval = 2e-5/' \
    "$inputs/tiny_box.prm" > long.prm
  grep -q 'end time  = 100' long.prm || fail "could not make long.prm"
}
# Start "$@" in the background, wait until its history.csv exists and a few snapshots are out.
start_and_wait() {
  "$@" > log.txt 2> err.txt &
  pid=$!
  for _ in $(seq 1 300); do
    [ "$(ls out/solution_*.vtu out/solution_*.pvtu 2>/dev/null | wc -l)" -ge 3 ] && return 0
    kill -0 "$pid" 2>/dev/null || fail "the run ended before it could be interrupted"
    sleep 0.1
  done
  kill -9 "$pid"; fail "no snapshots after 30 s"
}

interrupt() { # $1 signal name, $2 expected exit code, rest: the command
  local sig="$1" expected="$2"; shift 2
  long_deck
  start_and_wait "$@"
  # stdout is a file here: the start-up report must be on disk while the run goes on.
  grep -q "^time step" log.txt || fail "the start-up report is not in the log while the run goes on (not flushed)"
  sleep 0.5
  if [ "${SIGNAL_CHILDREN:-0}" = 1 ]; then
    pkill "-$sig" -P "$pid" -x shard || fail "no rank processes under mpirun"
  else
    kill -s "$sig" "$pid"
  fi
  local t0=$SECONDS code
  wait "$pid"; code=$?
  [ $((SECONDS - t0)) -le 20 ] || fail "took $((SECONDS - t0)) s to stop"
  [ "$code" -eq "$expected" ] || fail "exit code $code, expected $expected"
  grep -q "interrupted by SIG$sig" err.txt || fail "no 'interrupted by SIG$sig' message"
  [ "$(json_status out/run.json)" = "interrupted" ] || fail "run.json status is not 'interrupted'"
  no_temporaries out
  # The rows since the last snapshot are kept: history.csv ends at the step the message names,
  # at or after the last snapshot.
  local rows stopped last_step last_row_time last_snapshot_time
  rows=$(($(wc -l < out/history.csv) - 1))
  stopped=$(grep -o 'at step [0-9]*' err.txt | grep -o '[0-9]*$')
  last_step=$(tail -1 out/history.csv | cut -d, -f1)
  last_row_time=$(tail -1 out/history.csv | cut -d, -f2)
  last_snapshot_time=$(grep -o 'timestep="[^"]*"' out/solution.pvd | tail -1 | cut -d'"' -f2)
  [ -n "$stopped" ] && [ "$last_step" = "$stopped" ] || fail "history.csv ends at step $last_step, the run stopped at step $stopped"
  python3 -c "import sys; sys.exit(0 if float('$last_row_time') >= float('$last_snapshot_time') * (1 - 1e-12) else 1)" ||
    fail "history ends at $last_row_time s, before the last snapshot at $last_snapshot_time s"
  [ "$(python3 -c 'import json; print(json.load(open("out/run.json"))["steps"])')" = "$stopped" ] ||
    fail "run.json steps differ from the step the run stopped at ($stopped)"
  echo "ok: exit $code at step $stopped, $rows history rows to t = $last_row_time s (last snapshot $last_snapshot_time s), run.json interrupted at step $stopped, no temporary file"
}

case "$case_name" in
  sigterm) interrupt TERM 143 "$shard" run long.prm ;;
  sigint) interrupt INT 130 "$shard" run long.prm ;;
  sigterm_mpi)
    # A batch system's SIGTERM reaches every rank (Slurm signals the job step's processes; our
    # mpirun is their parent): both ranks stop at the same step, mpirun returns their 143.
    SIGNAL_CHILDREN=1 interrupt TERM 143 $mpiexec -np 2 "$shard" run long.prm ;;
  file_size_limit)
    # A write failure (here the file size limit, as a full disk would) is exit 4 naming the file
    # and the cause, not "internal error" with a deal.II trace. 5 MB leaves room for MPI's start-up
    # files; history.csv (every step, to 0.05 s) passes it.
    sed -e 's/set end time  = 5e-6/set end time  = 5e-2/' -e 's/set folder = out/set folder = out\n  set interval = 1e-3/' \
      "$inputs/tiny_box.prm" > big.prm
    (trap '' XFSZ; ulimit -f 5000; exec "$shard" run big.prm) > log.txt 2> err.txt
    code=$?
    [ "$code" -eq 4 ] || fail "exit code $code, expected 4"
    grep -q "output error.*cannot write.*File too large" err.txt || fail "no 'cannot write ... File too large' message"
    grep -qi "internal error\|stacktrace" err.txt && fail "an internal error or a trace was printed"
    [ "$(json_status out/run.json)" = "output-error" ] || fail "run.json status is not 'output-error'"
    no_temporaries out
    echo "ok: exit 4: $(grep -o 'cannot write.*' err.txt | head -1); run.json output-error" ;;
  rerun_same_folder)
    # A second, shorter run into the same folder replaces run.json at its start.
    sed 's/set end time  = 5e-6/set end time  = 2e-6/' "$inputs/tiny_box.prm" > a.prm
    "$shard" run a.prm > log.txt 2> err.txt || fail "first run failed"
    steps_first=$(python3 -c 'import json; print(json.load(open("out/run.json"))["steps"])')
    cp "$inputs/tiny_box.prm" a.prm
    echo '{"status": "stale", "steps": 99999}' > out/run.json
    "$shard" run a.prm > log.txt 2> err.txt || fail "second run failed"
    [ "$(json_status out/run.json)" = "completed" ] || fail "run.json not completed"
    steps=$(python3 -c 'import json; print(json.load(open("out/run.json"))["steps"])')
    rows=$(($(wc -l < out/history.csv) - 1))
    last=$(tail -1 out/history.csv | cut -d, -f1)
    [ "$last" = "$steps" ] || fail "history.csv ends at step $last, run.json says $steps"
    echo "ok: first run $steps_first steps, second $steps steps, history $rows rows to step $last, run.json completed" ;;
  tab_in_name)
    # A tab (and a quote) in the input name: run.json stays valid JSON.
    name=$'tab\tand"quote.prm'
    cp "$inputs/tiny_box.prm" "$name"
    "$shard" run "$name" > log.txt 2> err.txt || fail "run failed"
    input=$(python3 -c 'import json; print(repr(json.load(open("out/run.json"))["input"]))') || fail "run.json is not valid JSON"
    echo "ok: run.json parses, input = $input" ;;
  particles_truncated)
    # shard particles on a cut .vtp / .vtm is exit 2, not 0 with partial CSV.
    sed 's/set end time = 2e-7/set end time = 2e-8/' "$inputs/pd_tiny.prm" > p.prm
    "$shard" run p.prm > log.txt 2> err.txt || fail "the pd run failed"
    vtp=$(ls out/*.vtp | head -1); vtm=$(ls out/*.vtm | head -1)
    "$shard" particles "$vtm" > whole.csv 2> err.txt || fail "the whole snapshot is not readable"
    n=$(($(wc -l < whole.csv) - 1))
    size=$(stat -c %s "$vtp")
    for cut in 10 $((size / 3)) $((size / 2)) $((size - 12)) $((size - 3)); do
      head -c "$cut" "$vtp" > cut.vtp
      "$shard" particles cut.vtp > cut.csv 2> err.txt; code=$?
      [ "$code" -eq 2 ] || fail "a .vtp cut at $cut of $size bytes gave exit $code"
    done
    head -c 100 "$vtm" > cut.vtm
    "$shard" particles cut.vtm > cut.csv 2> err.txt; code=$?
    [ "$code" -eq 2 ] || fail "a cut .vtm gave exit $code"
    printf 'garbage\0\1\2 not xml' > garbage.vtp
    "$shard" particles garbage.vtp > cut.csv 2> err.txt; code=$?
    [ "$code" -eq 2 ] || fail "a garbage .vtp gave exit $code"
    echo "ok: whole snapshot $n particles; 5 cuts of a $size-byte .vtp, a cut .vtm and garbage: exit 2" ;;
  *) fail "unknown case" ;;
esac

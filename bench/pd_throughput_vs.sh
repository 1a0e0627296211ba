#!/usr/bin/env bash
# bench_pd_throughput of this tree against the same benchmark built from another commit (default:
# HEAD~1), in one run, interleaved (A B A B ...) on one pinned core, so that the machine's load
# falls on both alike. Prints each repeat and the ratio of the medians of the stepping time
# (this / other). The other commit is built in a temporary worktree (the PD core only: a few
# minutes).
#   bench/pd_throughput_vs.sh [COMMIT] [ROUNDS] [-- bench options]   (results/pd_throughput_vs.txt)
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/.." && pwd)"
commit="${1:-HEAD~1}"
rounds="${2:-3}"
shift $(( $# > 2 ? 2 : $# ))
[ "${1:-}" = "--" ] && shift
options=("$@")
[ ${#options[@]} -eq 0 ] && options=(--particles-per-side 40 --steps 30 --repeats 1)
this="$root/build/bench/bench_pd_throughput"
[ -x "$this" ] || { echo "build this tree first (scripts/build): $this is missing" >&2; exit 2; }
other_rev="$(git -C "$root" rev-parse --short "$commit")"
work="$(mktemp -d)"
trap 'git -C "$root" worktree remove --force "$work/src" >/dev/null 2>&1 || true; rm -rf "$work"' EXIT
git -C "$root" worktree add --detach "$work/src" "$commit" >/dev/null
cmake -S "$work/src" -B "$work/build" -DCMAKE_BUILD_TYPE=Release > "$work/configure.log" 2>&1
make -C "$work/build" -j2 bench_pd_throughput > "$work/build.log" 2>&1
other="$work/build/bench/bench_pd_throughput"
pin=(); command -v taskset > /dev/null && pin=(taskset -c 1)
{
  echo "# bench/pd_throughput_vs.sh: this tree ($(git -C "$root" rev-parse --short HEAD)$(git -C "$root" diff --quiet || echo ', modified')) against $other_rev, $(date -u +%Y-%m-%dT%H:%MZ), ${pin[*]} ${options[*]}, $rounds rounds"
  for r in $(seq 1 "$rounds"); do
    for side in other this; do
      exe=$other; [ $side = this ] && exe=$this
      line=$("${pin[@]}" "$exe" "${options[@]}" | grep '^repeat' | head -1)
      echo "$side $line"
    done
  done
} | tee "$work/runs.txt"
# The ratio of each round (this / other, run back to back) and their median: the machine's load
# drifts over minutes, so a round's two runs share it better than the medians of all runs.
ratio=$(python3 - "$work/runs.txt" <<'PY'
import re, statistics, sys
t = {"this": [], "other": []}
for line in open(sys.argv[1]):
    m = re.match(r"(this|other) repeat .*stepping ([0-9.]+) s", line)
    if m:
        t[m.group(1)].append(float(m.group(2)))
pairs = [a / b for a, b in zip(t["this"], t["other"])]
print("median stepping: this %.3f s, other %.3f s; per-round ratios %s; median ratio this / other %.3f"
      % (statistics.median(t["this"]), statistics.median(t["other"]), " ".join("%.3f" % r for r in pairs),
         statistics.median(pairs)))
PY
)
echo "$ratio" | tee -a "$work/runs.txt"
cp "$work/runs.txt" "$here/results/pd_throughput_vs.txt"

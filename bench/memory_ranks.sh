#!/usr/bin/env bash
# Peak resident memory per rank at 1, 2 and 4 ranks (oversubscribed is fine: memory, not time):
# a correspondence + JH-2 block of about 2.6e5 particles (dx = 0.25 mm, 20 x 20 x 10 mm), two
# steps, no VTU. Each rank's peak comes from run.json (`peak_resident_bytes_per_rank`, getrusage).
# Prints per rank count the largest and mean peak, the ideal 1-rank peak / p and the ratio largest
# / ideal (the issue asks for 1.3 plus the halo's share); and, since every process carries a fixed
# base (libraries, MPI, deal.II: the peak of the same block at dx = 2 mm, 1250 particles), the
# ideal base + (1-rank peak - base) / p with its ratio. Then the private memory (run.json
# `peak_private_bytes_per_rank`: the peak less the file-backed pages of the shared libraries,
# ~140 MB that the ranks of a node share) against the 1-rank private peak / p, with the halo's
# share (the ghosts of the rank with the most, from the start-up report, times the bytes of one
# particle's fields) taken off: the issue's figure.
#   bench/memory_ranks.sh [SHARD] [DX]     (writes bench/results/memory_ranks.txt)
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
shard="${1:-$here/../build/shard}"
dx="${2:-2.5e-4}"
mpirun_cmd=(mpirun --allow-run-as-root --oversubscribe)
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
cd "$work"
deck() {
cat <<DECK
subsection Problem
  set model    = pd
  set end time = 1e-8
end
subsection Time
  set max steps = 2
end
subsection Output
  set folder = out
  set write vtu = false
end
subsection Peridynamics
  set lattice spacing = $1
  set horizon factor  = 3.015
end
subsection Material 1
  set model         = jh2
  set parameter set = aluminium_nitride
end
subsection Body block
  set shape        = box
  set lower corner = 0, 0, 0
  set upper corner = 0.02, 0.02, 0.01
end
DECK
}
deck 2e-3 > base.prm
"$shard" run base.prm > log.txt
base=$(python3 -c 'import json; print("%.1f" % (json.load(open("out/run.json"))["memory"]["peak_resident_bytes_rank0"] / 1e6))')
deck "$dx" > d.prm

{
  echo "# bench/memory_ranks.sh on $(hostname), $(date -u +%Y-%m-%dT%H:%MZ), $(git -C "$here" rev-parse --short HEAD), dx = $dx m"
  echo "# base (process at 1250 particles): $base MB"
  echo "# ranks particles largest_MB mean_MB ideal_MB largest/ideal ideal_with_base_MB largest/ideal_with_base per-rank peaks (MB)"
  one=""
  one_private=""
  private_rows=""
  for p in 1 2 4; do
    rm -rf out
    if [ "$p" = 1 ]; then "$shard" run d.prm > log.txt; else "${mpirun_cmd[@]}" -np "$p" "$shard" run d.prm > log.txt; fi
    particles=$(sed -n 's/^particles *\([0-9]*\) .*/\1/p' log.txt)
    peaks=$(python3 -c 'import json; print(" ".join("%.1f" % (x / 1e6) for x in json.load(open("out/run.json"))["memory"]["peak_resident_bytes_per_rank"]))')
    # Bytes of one particle's fields (the start-up report): the cost of a ghost.
    bytes_ghost=$(sed -n 's/.*, \([0-9]*\) bytes per particle in.*/\1/p' log.txt | head -1)
    private=$(python3 -c 'import json; print(" ".join("%.1f" % (x / 1e6) for x in json.load(open("out/run.json"))["memory"]["peak_private_bytes_per_rank"]))')
    ghosts=$(sed -n 's/.*, \([0-9]*\) ghost particles on the rank with the most.*/\1/p' log.txt)
    largest_private=$(echo "$private" | tr ' ' '\n' | sort -g | tail -1)
    [ -z "$one_private" ] && one_private="$largest_private"
    private_rows+="$p ${ghosts:-0} $largest_private $(awk "BEGIN {printf \"%.1f\", $one_private / $p}") $(awk "BEGIN {printf \"%.2f\", $largest_private * $p / $one_private}") $(awk "BEGIN {printf \"%.1f\", ${ghosts:-0} * $bytes_ghost / 1e6}") $(awk "BEGIN {printf \"%.2f\", ($largest_private - ${ghosts:-0} * $bytes_ghost / 1e6) * $p / $one_private}") $private"$'\n'
    largest=$(echo "$peaks" | tr ' ' '\n' | sort -g | tail -1)
    mean=$(echo "$peaks" | tr ' ' '\n' | awk '{s += $1} END {printf "%.1f", s / NR}')
    [ -z "$one" ] && one="$largest"
    ideal=$(awk "BEGIN {printf \"%.1f\", $one / $p}")
    with_base=$(awk "BEGIN {printf \"%.1f\", $base + ($one - $base) / $p}")
    echo "$p $particles $largest $mean $ideal $(awk "BEGIN {printf \"%.2f\", $largest / $ideal}") $with_base $(awk "BEGIN {printf \"%.2f\", $largest / $with_base}") $peaks"
  done
  echo "# private memory (peak resident less the file-backed pages of the shared libraries, which the ranks of a node share):"
  echo "# halo share = ghosts x $bytes_ghost B (the fields of a particle; a ghost has no bonds)"
  echo "# ranks ghosts_max largest_private_MB ideal_MB largest/ideal halo_share_MB (largest-halo)/ideal per-rank private (MB)"
  printf "%s" "$private_rows"
} | tee "$here/results/memory_ranks.txt"

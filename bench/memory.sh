#!/usr/bin/env bash
# Memory per item: peak resident memory (run.json, getrusage) of short runs of growing size on
# one rank against the start-up estimate (app/size_estimate.cc). Prints one row a run and the
# per-item bytes fitted from the differences between sizes; the estimate's constants are these,
# rounded up (docs/performance.md, "Memory"). Memory is not noisy like time: one run a size.
#   bench/memory.sh [SHARD]     (writes bench/results/memory.txt)
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
shard="${1:-$here/../build/shard}"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
cd "$work"

pd_deck() { # lattice spacing, model (jh2: correspondence with JH-2; pmb: bond-based)
  local material
  if [ "${2:-jh2}" = pmb ]; then
    material="  set density       = 2200
  set bulk modulus  = 14.9e9
  set shear modulus = 14.9e9
  subsection Peridynamics
    set model = pmb
    set s00   = 0.0005
    set alpha = 0.25
  end"
  else
    material="  set model         = jh2
  set parameter set = aluminium_nitride"
  fi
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
$material
end
subsection Body block
  set shape        = box
  set lower corner = 0, 0, 0
  set upper corner = 0.02, 0.02, 0.01
end
DECK
}
fe_deck() { # global refinements of a 40 x 10 x 10 mm box of 4 x 1 x 1 cells
  cat <<DECK
subsection Problem
  set end time = 5e-8
end
subsection Mesh
  set source              = box
  set lower corner        = 0, 0, 0
  set upper corner        = 0.04, 0.01, 0.01
  set subdivisions        = 4, 1, 1
  set global refinements  = $1
end
subsection Output
  set folder = out
  set write vtu = false
end
subsection Material 1
  set density         = 7850
  set Young's modulus = 200e9
  set Poisson ratio   = 0.3
end
DECK
}
value() { sed -n "s/.*\"$2\": \([0-9.e+-]*\).*/\1/p" "$1" | head -1; }

{
  echo "# bench/memory.sh on $(hostname), $(date -u +%Y-%m-%dT%H:%MZ), $(git -C "$here" rev-parse --short HEAD)"
  echo "# kind size particles bonds cells peak_MB estimate_MB estimate/peak [field_bytes_per_particle]"
  rows=()
  for model in jh2 pmb; do
    for dx in 1e-3 6e-4 4e-4; do
      pd_deck "$dx" "$model" > d.prm
      "$shard" run d.prm > log.txt
      particles=$(sed -n 's/^particles *\([0-9]*\) .*/\1/p' log.txt)
      bonds=$(sed -n 's/.*m, \([0-9]*\) bonds.*/\1/p' log.txt)
      fields=$(sed -n 's/.* \([0-9]*\) bytes per particle in.*/\1/p' log.txt)
      peak=$(value out/run.json peak_resident_bytes_rank0); est=$(value out/run.json estimate_bytes_per_rank)
      echo "$model dx=$dx $particles $bonds 0 $(awk "BEGIN{printf \"%.1f %.1f %.2f\", $peak/1e6, $est/1e6, $est/$peak}") $fields"
    done
  done
  for r in 2 3 4; do
    fe_deck "$r" > d.prm
    "$shard" run d.prm > log.txt
    cells=$(sed -n 's/^mesh *\([0-9]*\) cells.*/\1/p' log.txt)
    peak=$(value out/run.json peak_resident_bytes_rank0); est=$(value out/run.json estimate_bytes_per_rank)
    echo "fe refinements=$r 0 0 $cells $(awk "BEGIN{printf \"%.1f %.1f %.2f\", $peak/1e6, $est/1e6, $est/$peak}")"
  done
} | tee table.txt
# Per-item bytes from the differences of consecutive sizes. The bonds grow nearly in proportion
# to the particles, so a two-unknown fit is ill-conditioned: the bond is taken at its allocation
# (13 bytes: int32 neighbour, state byte, |xi|) and the particle's bytes besides bonds are fitted
# from the largest two sizes of each model; the field registry's count (last column) is what the
# particle fields allocate. One fit per cell from the fe runs.
awk '
  $1 == "jh2" || $1 == "pmb" { n[$1]++; p[$1, n[$1]] = $3; b[$1, n[$1]] = $4; m[$1, n[$1]] = $6 * 1e6; fb[$1] = $9 }
  $1 == "fe" { k++; c[k] = $5; f[k] = $6 * 1e6 }
  END {
    split("jh2 pmb", kinds, " ")
    for (q = 1; q <= 2; q++) {
      x = kinds[q]; j = n[x]
      if (j >= 2) printf "# %s: %.0f bytes per particle besides its bonds at 13 bytes each (peak RSS, sizes %d-%d); fields %d bytes\n", x, ((m[x, j] - m[x, j-1]) - 13 * (b[x, j] - b[x, j-1])) / (p[x, j] - p[x, j-1]), j - 1, j, fb[x]
    }
    if (k >= 2) printf "# fitted: %.0f bytes per cell (last two fe runs)\n", (f[k] - f[k-1]) / (c[k] - c[k-1])
  }' table.txt | tee -a table.txt
cp table.txt "$here/results/memory.txt"

#!/usr/bin/env bash
# Regenerate every .msh in this folder from its .geo source with gmsh.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")"

if ! command -v gmsh >/dev/null 2>&1; then
    echo "error: gmsh not found; install it with scripts/install-deps" >&2
    exit 1
fi

# name  dimension
meshes=("bar_3d 3" "plate_2d 2")

for entry in "${meshes[@]}"; do
    read -r name dim <<<"$entry"
    gmsh "-$dim" -format msh41 "$name.geo" -o "$name.msh" >/dev/null
    echo "wrote meshes/$name.msh (MSH 4.1)"
    gmsh "-$dim" -format msh22 "$name.geo" -o "${name}_v2.msh" >/dev/null
    echo "wrote meshes/${name}_v2.msh (MSH 2.2)"
done

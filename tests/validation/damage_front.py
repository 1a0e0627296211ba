#!/usr/bin/env python3
"""The damage front of the history (region_damage_front) against a direct enumeration.

usage: damage_front.py --shard SHARD --input inputs/damage_front.prm --workdir DIR

The deck (inputs/damage_front.prm) notches a plate at rest: the lattice points (i + 1/2, j + 1/2) mm,
i < 20, j < 10, the horizon 3.015 mm, the notch along y = 5 mm from x = -1 to 10.3 mm. A point is
damaged when a neighbour closer than the horizon lies across y = 5 mm and their segment meets it
inside the notch (it crosses at x strictly between the ends); the front is the largest distance of a
damaged point from the region's centre (0, 5) mm. Every row of history.csv must give it to 1e-12
relative, run.json (printed to 6 digits) to 1e-5. Exits 1 otherwise.
"""
import argparse
import csv
import json
import math
import os
import shutil
import subprocess
import sys


def expected_front():
    dx, delta, y_notch, x_lo, x_hi = 1e-3, 3.015e-3, 5e-3, -1e-3, 10.3e-3
    points = [((i + 0.5) * dx, (j + 0.5) * dx) for i in range(20) for j in range(10)]
    damaged = set()
    for a, p in enumerate(points):
        for q in points:
            if q == p or math.dist(p, q) >= delta or (p[1] - y_notch) * (q[1] - y_notch) >= 0:
                continue
            x = p[0] + (y_notch - p[1]) / (q[1] - p[1]) * (q[0] - p[0])
            if x_lo < x < x_hi:
                damaged.add(a)
    return max(math.dist(points[a], (0.0, y_notch)) for a in damaged), len(damaged)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--shard", required=True)
    ap.add_argument("--input", required=True)
    ap.add_argument("--workdir", required=True)
    a = ap.parse_args()
    shutil.rmtree(a.workdir, ignore_errors=True)
    os.makedirs(a.workdir)
    r = subprocess.run([a.shard, "run", a.input], cwd=a.workdir, capture_output=True, text=True, timeout=300)
    if r.returncode != 0:
        print(r.stdout + r.stderr)
        return 1
    folder = os.path.join(a.workdir, "output", "damage_front")
    with open(os.path.join(folder, "history.csv"), newline="") as f:
        rows = list(csv.DictReader(f))
    with open(os.path.join(folder, "run.json")) as f:
        reported = float(json.load(f)["region_damage_front"])
    front, n = expected_front()
    worst = max(abs(float(row["region_damage_front"]) - front) for row in rows) if rows else float("inf")
    printed = abs(reported - front)
    print(f"enumeration: {n} damaged points, front {front:.15g} m; history ({len(rows)} rows): largest "
          f"difference {worst:.3g} m; run.json (6 digits): {reported} m")
    if not worst <= 1e-12 * front or not printed <= 1e-5 * front:
        print("FAIL: region_damage_front differs from the enumeration")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""Edge-on impact on float glass (issue 13): front speeds, cracks and fragments of one or more runs
of tests/validation/fracture/eoi_glass.prm, and mid-plane pictures.

usage: eoi.py --shard SHARD --root SOURCE_ROOT --workdir DIR [--variants now,before,strength]
              [--end-time 15e-6] [--picture FILE.png] [--json]

Variants (set-key overrides of the deck):
  now       the deck as it is: G_c = 3.8 J/m^2 by Foster's energy criterion, scaled families,
            comminution by the JH-2 damage only
  before    the model before issue 13: damage-driven breaking (a bond breaks when an end's JH-2
            damage reaches 1), renormalised families, minimum intact fraction 0.5, no G_c
  strength  the stretch criterion at the JH-2 tensile strength, s_c = T / E = 0.15 GPa / 74.6 GPa
  weibull   `now` with Weibull flaws of modulus 6
  slow      `now` at 150 m/s
Per snapshot (1 us apart) and per variant, on the tile's particles (reference positions):
  crack front     the largest x (distance from the impact face along the axis, |y| < 5 mm) of a
                  particle with bond damage phi >= 0.3
  comminution     the same for the JH-2 damage D >= 0.99
  pressure peak   the x of the largest pressure there in the glass with D < 0.5 (the pulse
                  ahead of the comminuted zone; the contact zone has the largest pressure of all)
  20 MPa front    the same for |pressure| >= 20 MPa (the foot of the pulse, about 1 % of its
                  peak: not the wave speed, which the peak's arrival gives)
The speeds are straight-line fits of the fronts over the snapshots from 3 us until the front is
within 2 horizons of the far edge or first moves back. 'cracked ahead' counts particles with phi >= 0.3 and D < 0.5
(tensile cracks, not comminution), 'fragments without damage' free fragments with phi < 0.5.
The picture (gnuplot) shows phi on the lattice layer next to the mid-plane at 5, 10 and 15 us.
"""
import argparse
import csv
import io
import json
import math
import os
import shutil
import subprocess
import sys

DX, DELTA, LENGTH = 1e-3, 3.015e-3, 0.06
VARIANTS = {
    "now": [],
    "before": ["Material 1/Peridynamics/fracture energy=0", "Material 1/Peridynamics/damage breaking=true",
               "Material 1/Peridynamics/thinned family=renormalised",
               "Material 1/Peridynamics/minimum intact fraction=0.5"],
    "strength": ["Material 1/Peridynamics/fracture energy=0", "Material 1/Peridynamics/critical stretch=2.0e-3"],
    "weibull": ["Material 1/Peridynamics/Weibull modulus=6"],
    "slow": ["Body projectile/initial velocity=150; 0; 0"],
}


def run(a, name):
    folder = os.path.join(a.workdir, name)
    if not a.reuse or not os.path.exists(os.path.join(folder, "out", "history.csv")):
        shutil.rmtree(folder, ignore_errors=True)
        os.makedirs(folder)
        deck = os.path.join(folder, "eoi.prm")
        shutil.copy(os.path.join(a.root, "tests/validation/fracture/eoi_glass.prm"), deck)
        keys = [f"Output/folder={folder}/out", f"Problem/end time={a.end_time!r}"] + VARIANTS[name]
        subprocess.run([os.path.join(a.root, "scripts/set-key"), deck] + keys, check=True)
        with open(os.path.join(folder, "log.txt"), "w") as log:
            subprocess.run([a.shard, "run", deck], check=True, stdout=log)
    return os.path.join(folder, "out")


def read(shard, snapshot):
    text = subprocess.run([shard, "particles", snapshot], check=True, capture_output=True, text=True).stdout
    out = []
    for r in csv.DictReader(io.StringIO(text)):
        if int(r["body"]) != 0:
            continue
        out.append((float(r["x"]) - float(r["displacement_x"]), float(r["y"]) - float(r["displacement_y"]),
                    float(r["z"]) - float(r["displacement_z"]), float(r["damage"]), float(r["material_damage"]),
                    float(r["pressure"]), int(float(r["fragment"]))))
    return out


def front(points, test):
    xs = [p[0] for p in points if abs(p[1]) < 5e-3 and test(p)]
    return max(xs) if xs else 0.0


def fit(times, xs):
    pts = []
    for t, x in zip(times, xs):
        if pts and x < pts[-1][1]:
            break  # a reflection from the far edge
        if t >= 3e-6 - 1e-12 and 0 < x < LENGTH - 2 * DELTA:
            pts.append((t, x))
    if len(pts) < 3:
        return math.nan
    mt = sum(t for t, _ in pts) / len(pts)
    mx = sum(x for _, x in pts) / len(pts)
    return sum((t - mt) * (x - mx) for t, x in pts) / sum((t - mt) ** 2 for t, _ in pts)


def analyse(a, name, out):
    snaps = sorted(f for f in os.listdir(out) if f.startswith("particles_") and f.endswith(".vtp"))
    times, crack, comm, wave, peak, layers = [], [], [], [], [], {}
    last = None
    for k, s in enumerate(snaps):
        pts = read(a.shard, os.path.join(out, s))
        t = k * 1e-6
        times.append(t)
        crack.append(front(pts, lambda p: p[3] >= 0.3))
        comm.append(front(pts, lambda p: p[4] >= 0.99))
        wave.append(front(pts, lambda p: abs(p[5]) >= 20e6))
        axis = [p for p in pts if abs(p[1]) < 5e-3 and p[4] < 0.5]  # the pulse in the intact glass
        peak.append(max(axis, key=lambda p: p[5])[0] if axis and max(p[5] for p in axis) > 0 else 0.0)
        if k in (5, 10, 15):
            layers[k] = [(p[0], p[1], p[3]) for p in pts if abs(p[2] - 0.5 * DX) < 1e-6]
        last = pts
    r = {
        "variant": name,
        "crack_front_speed": fit(times, crack),
        "comminution_front_speed": fit(times, comm),
        "wave_front_speed": fit(times, wave),
        "pressure_peak_speed": fit(times, peak),
        "fronts_mm": {f"{t * 1e6:.0f}us": [round(1e3 * c, 2), round(1e3 * d, 2), round(1e3 * q, 2), round(1e3 * w, 2)]
                      for t, c, d, q, w in zip(times, crack, comm, peak, wave)},
        "cracked_ahead": sum(1 for p in last if p[3] >= 0.3 and p[4] < 0.5),
        "comminuted": sum(1 for p in last if p[4] >= 0.99),
        "damaged": sum(1 for p in last if p[3] > 0),
        "fragments": sum(1 for p in last if p[6]),
        "fragments_without_damage": sum(1 for p in last if p[6] and p[3] < 0.5),
        "particles": len(last),
    }
    return r, layers


def picture(a, layers, path):
    names = list(layers)
    data = {}
    for n in names:
        for k, pts in layers[n].items():
            f = os.path.join(a.workdir, f"layer_{n}_{k}.dat")
            with open(f, "w") as out:
                for x, y, phi in pts:
                    out.write(f"{1e3 * x:.3f} {1e3 * y:.3f} {phi:.4f}\n")
            data[(n, k)] = f
    rows, cols = len(names), 3
    gp = [f'set terminal pngcairo size {330 * cols + 120},{300 * rows + 60} font "sans,9"', f'set output "{path}"',
          f'set multiplot layout {rows},{cols} title "float-glass edge-on impact, 300 m/s: bond damage phi on the '
          f'mid-plane (impact on the left edge)"',
          "set size ratio -1", "set xrange [0:60]", "set yrange [-30:30]", "set cbrange [0:1]",
          'set palette defined (0 "white", 0.05 "#c6dbef", 0.3 "#2171b5", 0.6 "#cb181d", 1 "black")']
    for n in names:
        for k in (5, 10, 15):
            gp.append(f'set title "{n}, {k} us"')
            if (n, k) in data:
                gp.append(f'plot "{data[(n, k)]}" u 1:2:3 w p pt 5 ps 0.35 lc palette notitle')
            else:
                gp.append("plot NaN notitle")
    gp.append("unset multiplot")
    subprocess.run(["gnuplot"], input="\n".join(gp), text=True, check=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--shard", required=True)
    ap.add_argument("--root", required=True)
    ap.add_argument("--workdir", required=True)
    ap.add_argument("--variants", default="now,before,strength")
    ap.add_argument("--end-time", type=float, default=15e-6)
    ap.add_argument("--reuse", action="store_true", help="analyse a variant's existing output instead of running it")
    ap.add_argument("--picture", help="mid-plane maps at 5, 10 and 15 us (PNG, needs gnuplot)")
    a = ap.parse_args()
    os.makedirs(a.workdir, exist_ok=True)
    results, layers = {}, {}
    for name in a.variants.split(","):
        if name not in VARIANTS:
            print(f"eoi.py: unknown variant '{name}' (expected one of {', '.join(VARIANTS)})", file=sys.stderr)
            return 2
        results[name], layers[name] = analyse(a, name, run(a, name))
        r = results[name]
        print(f"{name:9s} crack front {r['crack_front_speed']:6.0f} m/s, comminution front "
              f"{r['comminution_front_speed']:6.0f} m/s, pressure peak {r['pressure_peak_speed']:6.0f} m/s, 20 MPa front "
              f"{r['wave_front_speed']:6.0f} m/s; at the end "
              f"{r['damaged']} of {r['particles']} tile particles damaged, {r['comminuted']} comminuted, "
              f"{r['cracked_ahead']} cracked outside the comminuted zone, {r['fragments']} fragments "
              f"({r['fragments_without_damage']} with phi < 0.5)")
        print("          fronts (crack, comminution, pressure peak, 20 MPa) [mm]: " +
              ", ".join(f"{t} {v[0]:.0f}/{v[1]:.0f}/{v[2]:.0f}/{v[3]:.0f}" for t, v in r["fronts_mm"].items()))
    with open(os.path.join(a.workdir, "results.json"), "w") as f:
        json.dump(results, f, indent=1)
    if a.picture:
        picture(a, layers, a.picture)
    return 0


if __name__ == "__main__":
    sys.exit(main())

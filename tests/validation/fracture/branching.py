#!/usr/bin/env python3
"""V13 (issue 13): dynamic crack branching in soda-lime glass (Ha & Bobaru 2010), the
correspondence model against the bond-based PMB on the same lattice.

usage: branching.py --shard SHARD --root SOURCE_ROOT --workdir DIR [--horizon 1e-3] [--m 3]
                    [--models pmb,correspondence,energy,stretch,renormalised] [--end-time 43e-6] [--check]

Runs tests/validation/fracture/branching.prm once per model (pmb; correspondence, the defaults:
scaled families and the energy criterion; stretch: scaled, bond failure = stretch; renormalised:
the model before issue 13, renormalised families with minimum intact fraction 0.5 and stretch) with the horizon, the spacing delta / m and
the loaded rows moved with dx, then measures with scripts/crack-metrics: the crack path and its
tip per snapshot, the crack speed (a straight-line fit of the tip position over the snapshots
between one horizon past the notch and the first branching or the far edge), the first
branching (time and x), the band of damaged particles (phi >= 0.1) across the path and the
largest distance of any damage (phi > 0.02) from it, in horizons, the angle of the path before
branching, the crack length (the path polylines), the dissipated energy against G_c x length x
thickness, and the energy balance. With --check, exits 1 unless the issue's targets hold (see
TARGETS); every figure is printed first.
"""
import argparse
import csv
import json
import math
import os
import re
import shutil
import subprocess
import sys

G_C, E, NU, RHO, SIGMA, THICKNESS = 3.8, 72e9, 1.0 / 3.0, 2440.0, 2e6, 1e-3
NOTCH_TIP = 0.05
# The targets of issue 13 for the correspondence model (and the PMB where stated).
TARGETS = {
    "band_horizons": 2.0,      # damaged particles across the crack (phi >= 0.1), median over the path
    "far_horizons": 2.0,       # no damage (phi > 0.02) farther than this from the path
    "angle_vs_pmb_deg": 3.0,   # path angle before branching against the PMB's
    "dissipated_vs_gc": 0.10,  # |dissipated / (G_c L t) - 1|
    "balance": 0.02,           # |energy balance error| (relative)
}


def rayleigh_speed(E, nu, rho, plane_stress=True):
    """Rayleigh wave speed of the plane-stress (or 3D) solid: the root of the Rayleigh equation."""
    G = E / (2 * (1 + nu))
    lam = E * nu / ((1 + nu) * (1 - 2 * nu))
    if plane_stress:
        lam = 2 * lam * G / (lam + 2 * G)
    cp, cs = math.sqrt((lam + 2 * G) / rho), math.sqrt(G / rho)
    f = lambda c: (2 - (c / cs) ** 2) ** 2 - 4 * math.sqrt(1 - (c / cp) ** 2) * math.sqrt(1 - (c / cs) ** 2)
    lo, hi = 0.5 * cs, 0.999999 * cs
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if f(lo) * f(mid) <= 0:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


def run_model(a, model):
    dx = a.horizon / a.m
    folder = os.path.join(a.workdir, model)
    shutil.rmtree(folder, ignore_errors=True)
    os.makedirs(folder)
    deck = os.path.join(folder, "branching.prm")
    shutil.copy(os.path.join(a.root, "tests/validation/fracture/branching.prm"), deck)
    keys = [
        f"Output/folder={folder}/out",
        f"Peridynamics/lattice spacing={dx!r}",
        f"Peridynamics/horizon={a.horizon!r}",
        f"Problem/end time={a.end_time!r}",
        f"Material 1/Peridynamics/model={'pmb' if model == 'pmb' else 'correspondence'}",
        f"Particle set top/lower corner=-0.001, {0.04 - 0.999 * dx!r}",
        f"Particle set top/value=0; {SIGMA / dx!r}",
        f"Particle set bottom/upper corner=0.101, {0.999 * dx!r}",
        f"Particle set bottom/value=0; {-SIGMA / dx!r}",
    ]
    if a.shear:
        # Mixed mode: a shear traction tau on all four edges (top +x, bottom -x, right +y, left
        # -y; the outermost rows and columns, the corners left to the rows), in equilibrium with
        # no net moment, on top of the tension.
        keys += [f"Particle set top/value={a.shear / dx!r}; {SIGMA / dx!r}",
                 f"Particle set bottom/value={-a.shear / dx!r}; {-SIGMA / dx!r}",
                 "Particle set top/components=", "Particle set bottom/components="]
        for side, lo, hi, sign in (("left", -0.001, 0.999 * dx, -1), ("right", 0.1 - 0.999 * dx, 0.101, 1)):
            with open(deck, "a") as f:
                f.write(f"subsection Particle set {side}\n  set shape = box\n  set lower corner = {lo!r}, {1.001 * dx!r}\n"
                        f"  set upper corner = {hi!r}, {0.04 - 1.001 * dx!r}\n  set type = body-force\n"
                        f"  set value = 0; {sign * a.shear / dx!r}\nend\n")
    if model in ("stretch", "renormalised"):
        keys.append("Material 1/Peridynamics/bond failure=stretch")
    if model == "renormalised":
        keys += ["Material 1/Peridynamics/thinned family=renormalised", "Material 1/Peridynamics/minimum intact fraction=0.5"]
    keys += a.set
    subprocess.run([os.path.join(a.root, "scripts/set-key"), deck] + keys, check=True)
    log = subprocess.run([a.shard, "run", deck], check=True, capture_output=True, text=True).stdout
    balance = float(re.search(r"balance error (\S+) \(relative\)", log).group(1))
    with open(os.path.join(folder, "out/history.csv")) as f:
        last = list(csv.DictReader(f))[-1]
    return folder, dx, balance, float(last["dissipated_energy"])


def metrics(a, snapshot, dx, band_damage):
    out = subprocess.run([os.path.join(a.root, "scripts/crack-metrics"), snapshot, "--dx", repr(dx), "--horizon",
                          repr(a.horizon), "--from", repr(NOTCH_TIP + 0.5 * dx), "--band-damage", repr(band_damage),
                          "--shard", a.shard, "--json"], check=True, capture_output=True, text=True).stdout
    return json.loads(out)


def crack_length(path, dx):
    """Length of the path polylines: each point joined to the nearest point of the next column."""
    by_col = {}
    for x, y in path:
        by_col.setdefault(round(x / dx), []).append(y)
    length = 0.0
    for c, ys in by_col.items():
        nxt = by_col.get(c + 1)
        for y in ys:
            if nxt:
                length += math.hypot(dx, min(abs(y - v) for v in nxt))
            else:
                length += dx
    return length


def analyse(a, model):
    folder, dx, balance, dissipated = run_model(a, model)
    snaps = sorted(f for f in os.listdir(os.path.join(folder, "out")) if f.startswith("particles_") and f.endswith(".vtp"))
    tips, branch = [], None
    for k, name in enumerate(snaps):
        t = k * 1e-6
        m = metrics(a, os.path.join(folder, "out", name), dx, 0.02)
        if m.get("path_points", 0) == 0:
            continue
        tips.append((t, m["tip"]))
        if branch is None and m["max_paths_per_column"] >= 2:
            xs = {}
            for x, _ in m["path"]:
                xs[x] = xs.get(x, 0) + 1
            branch = (t, min(x for x, n in xs.items() if n >= 2))
    final = metrics(a, os.path.join(folder, "out", snaps[-1]), dx, 0.02)
    band = metrics(a, os.path.join(folder, "out", snaps[-1]), dx, 0.1)
    # Crack speed: tip positions from one horizon past the notch to the branching (or 2 horizons
    # before the far edge).
    t_end = branch[0] if branch else math.inf
    pts = [(t, x) for t, x in tips if x > NOTCH_TIP + a.horizon and t <= t_end and x < 0.1 - 2 * a.horizon]
    speed = math.nan
    if len(pts) >= 3:
        mt = sum(t for t, _ in pts) / len(pts)
        mx = sum(x for _, x in pts) / len(pts)
        speed = sum((t - mt) * (x - mx) for t, x in pts) / sum((t - mt) ** 2 for t, _ in pts)
    # The angle of the path before branching (or over the whole of a single crack).
    before = [(x, y) for x, y in final["path"] if branch is None or x < branch[1]]
    angle = math.nan
    if len(before) >= 3:
        mx = sum(x for x, _ in before) / len(before)
        my = sum(y for _, y in before) / len(before)
        angle = math.degrees(math.atan2(sum((x - mx) * (y - my) for x, y in before), sum((x - mx) ** 2 for x, _ in before)))
    length = crack_length(final["path"], dx)
    return {
        "model": model,
        "dx": dx,
        "balance": balance,
        "dissipated": dissipated,
        "crack_length": length,
        "dissipated_vs_gc": dissipated / (G_C * length * THICKNESS),
        "tip_final": final["tip"],
        "speed": speed,
        "branch_time": branch[0] if branch else None,
        "branch_x": branch[1] if branch else None,
        "angle_deg": angle,
        "band_horizons": band["band_median_horizons"],
        "band_max_horizons": band["band_max_horizons"],
        "far_horizons": final["far_horizons"],
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--shard", required=True)
    ap.add_argument("--root", required=True)
    ap.add_argument("--workdir", required=True)
    ap.add_argument("--horizon", type=float, default=1e-3)
    ap.add_argument("--m", type=float, default=3)
    ap.add_argument("--models", default="pmb,correspondence")
    ap.add_argument("--end-time", type=float, default=43e-6, help="[s]; the paper's run ends at 43 us")
    ap.add_argument("--shear", type=float, default=0.0,
                    help="shear traction tau on the four edges with the tension (mixed mode) [Pa]")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION/KEY=VALUE",
                    help="another key of the deck for every model (scripts/set-key form; repeatable)")
    ap.add_argument("--check", action="store_true")
    ap.add_argument("--dissipated-tolerance", type=float, default=TARGETS["dissipated_vs_gc"],
                    help="|dissipated / (G_c L t) - 1| allowed by --check (issue 13's target: 0.10)")
    a = ap.parse_args()
    os.makedirs(a.workdir, exist_ok=True)
    cR = rayleigh_speed(E, NU, RHO)
    print(f"branching benchmark: delta {a.horizon * 1e3:g} mm, m {a.m:g}, shear {a.shear / 1e6:g} MPa, Rayleigh speed "
          f"{cR:.0f} m/s (plane stress)")
    results = {m: analyse(a, m) for m in a.models.split(",")}
    for r in results.values():
        where = "none"
        if r["branch_time"] is not None:
            where = "at %.0f us, x = %.1f mm" % (r["branch_time"] * 1e6, r["branch_x"] * 1e3)
        print(f"{r['model']:15s} speed {r['speed']:7.0f} m/s ({r['speed'] / cR:.3f} c_R), branching {where}, "
              f"tip {r['tip_final'] * 1e3:.1f} mm, angle {r['angle_deg']:.2f} deg, band {r['band_horizons']:.2f} "
              f"(max {r['band_max_horizons']:.2f}) horizons, far {r['far_horizons']:.2f} horizons, crack "
              f"{r['crack_length'] * 1e3:.1f} mm, dissipated / (G_c L t) {r['dissipated_vs_gc']:.3f}, balance {r['balance']:.4f}")
    with open(os.path.join(a.workdir, "results.json"), "w") as f:
        json.dump(results, f, indent=1)
    if not a.check:
        return 0
    failed = []
    for name, r in results.items():
        if name == "pmb":
            continue
        if not r["band_horizons"] <= TARGETS["band_horizons"]:
            failed.append(f"{name}: band {r['band_horizons']:.2f} horizons > {TARGETS['band_horizons']}")
        if not r["far_horizons"] <= TARGETS["far_horizons"]:
            failed.append(f"{name}: damage {r['far_horizons']:.2f} horizons from the path > {TARGETS['far_horizons']}")
        if "pmb" in results and not abs(r["angle_deg"] - results["pmb"]["angle_deg"]) <= TARGETS["angle_vs_pmb_deg"]:
            failed.append(f"{name}: path angle {r['angle_deg']:.2f} deg against the PMB's {results['pmb']['angle_deg']:.2f}")
        if abs(r["dissipated_vs_gc"] - 1) > TARGETS["dissipated_vs_gc"]:
            print(f"NOT MET: {name}: dissipated / (G_c L t) = {r['dissipated_vs_gc']:.3f}, issue 13's target is within "
                  f"{TARGETS['dissipated_vs_gc']:.2f}")
        if not abs(r["dissipated_vs_gc"] - 1) <= a.dissipated_tolerance:
            failed.append(f"{name}: dissipated / (G_c L t) = {r['dissipated_vs_gc']:.3f}")
        if not r["speed"] < cR:
            failed.append(f"{name}: crack speed {r['speed']:.0f} m/s not below the Rayleigh speed {cR:.0f} m/s")
    for name, r in results.items():
        if not abs(r["balance"]) <= TARGETS["balance"]:
            failed.append(f"{name}: energy balance error {r['balance']:.4f}")
    for f in failed:
        print("FAILED:", f)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())

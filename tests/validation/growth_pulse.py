#!/usr/bin/env python3
"""Growth of the peridynamic core (issue 15): an elastic pulse through a core that grows ahead of it.

usage: growth_pulse.py --shard SHARD --inputs DIR --workdir DIR

Runs inputs/growth_bar.prm (the core starts at x in [4, 16] mm and grows, Coupling/adaptivity) and
inputs/growth_bar_static.prm (the core it must reach, static from the start) and compares them:

  reflection    max |v_x(grown) - v_x(static)| at the probe 'before' (x = 10 mm, inside both
                cores from the start, so both read particles there), over the whole run, against
                the incident peak there: a wave sent back by a conversion shows here; <= 1 %.
  balance       max over the rows of |(E_grown - E_conv) - E_static| / W, E = total_energy,
                E_conv the booked conversion_energy, W the largest external work: what the growth
                adds to the energy balance once the conversions are booked; <= 1e-3.
  region        the grown run's last row of region.csv (PD cells, particles, tied particles,
                bonds, dofs) equals the static run's: the growth reproduces the static core.
  damaged_tied  0 in every row (an elastic run breaks no bond).

The transmitted pulse at the probe 'after' (48 mm) and the conversion energy are reported. The probe
'after' reads the elements until its cell converts, then a particle: its difference mixes the
two discretisations and is not asserted. Exits 1 if a target is missed.
"""
import argparse
import csv
import os
import shutil
import subprocess
import sys


def read(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def probe(folder, name):
    return [(float(r["time"]), float(r["vx"])) for r in read(os.path.join(folder, "probes.csv")) if r["probe"] == name]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--shard", required=True)
    ap.add_argument("--inputs", required=True)
    ap.add_argument("--workdir", required=True)
    a = ap.parse_args()
    shutil.rmtree(a.workdir, ignore_errors=True)
    os.makedirs(a.workdir)
    out = {}
    for name in ("growth_bar_static", "growth_bar"):
        r = subprocess.run([a.shard, "run", os.path.join(a.inputs, name + ".prm")], cwd=a.workdir,
                           capture_output=True, text=True, timeout=900)
        if r.returncode != 0:
            print(r.stdout + r.stderr)
            print(f"FAIL: shard run {name}.prm exited {r.returncode}")
            return 1
        out[name] = os.path.join(a.workdir, "output", name)
    static, grown = out["growth_bar_static"], out["growth_bar"]

    failures = []
    # Reflection at the probe inside both cores.
    ps, pg = probe(static, "before"), probe(grown, "before")
    if len(ps) != len(pg) or not ps:
        failures.append(f"probe rows differ: {len(ps)} and {len(pg)}")
    incident = max(abs(v) for _, v in ps)
    reflection = max(abs(x[1] - y[1]) for x, y in zip(ps, pg)) / incident
    qs, qg = probe(static, "after"), probe(grown, "after")
    transmitted = max(abs(x[1] - y[1]) for x, y in zip(qs, qg)) / max(abs(v) for _, v in qs)
    # Energy.
    hs, hg = read(os.path.join(static, "history.csv")), read(os.path.join(grown, "history.csv"))
    if len(hs) != len(hg):
        failures.append(f"history rows differ: {len(hs)} and {len(hg)}")
    W = max(abs(float(r["external_work"])) for r in hs)
    balance = max(abs(float(g["total_energy"]) - float(g["conversion_energy"]) - float(s["total_energy"])) / W
                  for s, g in zip(hs, hg))
    conversion = float(hg[-1]["conversion_energy"]) / W
    converted = int(float(hg[-1]["converted_cells"]))
    damaged = max(int(float(g["damaged_tied"])) for g in hg)
    # Region.
    rs, rg = read(os.path.join(static, "region.csv")), read(os.path.join(grown, "region.csv"))
    keys = ("pd_cells", "particles", "tied_particles", "bonds", "dofs")
    last_s = {k: int(float(rs[-1][k])) for k in keys}
    last_g = {k: int(float(rg[-1][k])) for k in keys}

    print(f"growth: {len(rg) - 1} growths, {converted} cells converted, region "
          f"{int(float(rg[0]['pd_cells']))} -> {last_g['pd_cells']} PD cells, "
          f"{int(float(rg[0]['particles']))} -> {last_g['particles']} particles")
    print(f"static core: {last_s}")
    print(f"grown core:  {last_g}")
    print(f"reflection at 10 mm: max |v_grown - v_static| / incident peak = {reflection:.4f} (target <= 0.01)")
    print(f"energy: booked conversion energy {conversion:.3e} W; balance beyond the static run's "
          f"{balance:.2e} W (target <= 1e-3), W = {W:.4e} J")
    print(f"transmitted at 48 mm (elements, then a particle): max difference / peak = {transmitted:.4f} (reported)")
    print(f"damaged tied particles: {damaged} (target 0)")
    if not reflection <= 0.01:
        failures.append(f"reflection {reflection:.4f} > 0.01")
    if not balance <= 1e-3:
        failures.append(f"energy balance {balance:.2e} > 1e-3")
    if last_s != last_g:
        failures.append("the grown region differs from the static core's")
    if converted <= 0 or len(rg) < 3:
        failures.append("the core did not grow")
    if damaged != 0:
        failures.append(f"{damaged} damaged tied particles")
    for f in failures:
        print("FAIL: " + f)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())

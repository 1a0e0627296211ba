#!/usr/bin/env python3
"""Growth of the peridynamic core (issue 15): a grown core against the static core it must reproduce.

usage: growth.py --case pulse|impact|refinement|momentum --shard SHARD --inputs DIR --workdir DIR

pulse: inputs/growth_bar.prm (an elastic pulse enters a steel bar whose core starts at x in [4, 16]
  mm and grows ahead of it) against inputs/growth_bar_static.prm (the core it reaches, static):
  reflection    max |v_x(grown) - v_x(static)| at the probe 'before' (x = 10 mm, inside both
                cores from the start, so both read particles there), over the whole run, against
                the incident peak there: a wave sent back by a conversion shows here; <= 1 %.
  balance       max over the rows of |(E_grown - E_conv) - E_static| / W, E = total_energy,
                E_conv the booked conversion_energy, W the largest external work: what the growth
                adds to the energy balance once the conversions are booked; <= 1e-3.
  region        the grown run's last row of region.csv (PD cells, particles, tied particles,
                bonds, dofs) equals the static run's: the growth reproduces the static core.
  The transmitted pulse at the probe 'after' (48 mm) is reported: that probe reads the elements
  until its cell converts, then a particle, so its difference mixes two discretisations.

impact: inputs/growth_impact.prm (a steel cylinder at 300 m/s into an AlN plate whose core starts
  at 8 mm radius and grows) against inputs/growth_impact_static.prm (a static core of 14 mm):
  broken bonds at 3 us within 5 %; damaged particles (phi > 0) within 5 % (counted, not as the
  damaged fraction: the two runs hold different particle sets, and the particles outside either
  core are undamaged elements).

refinement: inputs/growth_bar_coarse.prm (the pulse of 'pulse' on a far field of 4 mm cells, refined
  ahead of the growing core to 2 mm) against inputs/growth_bar_prerefined.prm (the same mesh refined
  beyond x = 4 mm before the run, no refinement during it): the refinement must change nothing but
  when the cells were halved, so
  region        every row of region.csv but the dofs (PD cells, particles, tied particles, bonds)
                equals the reference's, and the last row's dofs too (the same final mesh);
  pulse         max |v_x| difference at the probes 'before' (12 mm) and 'after' (48 mm) <= 1e-3
                of the incident peak, and max |E - E_ref| over the history rows <= 1e-6 W;
  refined       the coarse run refined cells during the run (refined_cells > 0), the reference none.

momentum: inputs/growth_free_plate.prm (a free 2D plate, a velocity bump spreading; the core grows
  and its cells are refined ahead of it while they move): nothing acts on the plate, so
  momentum       max |P(t) - P(0)| / |P(0)| over the rows <= 1e-10 (history momentum_x, _y);
  balance        max |E(t) - E_conv(t) - E(0)| / E(0) <= 1e-3 (E = total_energy, E_conv the booked
                 conversion_energy, conversions and refinements);
  and cells were refined and converted during the run.

All cases: damaged_tied 0 in every row of the grown run (the margin keeps the damage away from
the layer), and the core grew. Exits 1 if a target is missed.
"""
import argparse
import csv
import json
import os
import shutil
import subprocess
import sys


def read(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def probe(folder, name):
    return [(float(r["time"]), float(r["vx"])) for r in read(os.path.join(folder, "probes.csv")) if r["probe"] == name]


def run(shard, deck, workdir):
    r = subprocess.run([shard, "run", deck], cwd=workdir, capture_output=True, text=True, timeout=900)
    if r.returncode != 0:
        print(r.stdout + r.stderr)
        raise SystemExit(f"FAIL: shard run {deck} exited {r.returncode}")
    return os.path.join(workdir, "output", os.path.splitext(os.path.basename(deck))[0])


def grew(grown, failures):
    """The growth's common checks: the core grew, no damaged tied particle. Returns the history."""
    hg = read(os.path.join(grown, "history.csv"))
    rg = read(os.path.join(grown, "region.csv"))
    converted = int(float(hg[-1]["converted_cells"]))
    damaged = max(int(float(g["damaged_tied"])) for g in hg)
    print(f"growth: {len(rg) - 1} growths, {converted} cells converted, region "
          f"{int(float(rg[0]['pd_cells']))} -> {int(float(rg[-1]['pd_cells']))} PD cells, "
          f"{int(float(rg[0]['particles']))} -> {int(float(rg[-1]['particles']))} particles; "
          f"damaged tied particles: {damaged} (target 0)")
    if converted <= 0 or len(rg) < 2:
        failures.append("the core did not grow")
    if damaged != 0:
        failures.append(f"{damaged} damaged tied particles")
    return hg


def pulse(a, failures):
    static = run(a.shard, os.path.join(a.inputs, "growth_bar_static.prm"), a.workdir)
    grown = run(a.shard, os.path.join(a.inputs, "growth_bar.prm"), a.workdir)
    hg = grew(grown, failures)
    ps, pg = probe(static, "before"), probe(grown, "before")
    if len(ps) != len(pg) or not ps:
        failures.append(f"probe rows differ: {len(ps)} and {len(pg)}")
    incident = max(abs(v) for _, v in ps)
    reflection = max(abs(x[1] - y[1]) for x, y in zip(ps, pg)) / incident
    qs, qg = probe(static, "after"), probe(grown, "after")
    transmitted = max(abs(x[1] - y[1]) for x, y in zip(qs, qg)) / max(abs(v) for _, v in qs)
    hs = read(os.path.join(static, "history.csv"))
    if len(hs) != len(hg):
        failures.append(f"history rows differ: {len(hs)} and {len(hg)}")
    W = max(abs(float(r["external_work"])) for r in hs)
    balance = max(abs(float(g["total_energy"]) - float(g["conversion_energy"]) - float(s["total_energy"])) / W
                  for s, g in zip(hs, hg))
    conversion = float(hg[-1]["conversion_energy"]) / W
    keys = ("pd_cells", "particles", "tied_particles", "bonds", "dofs")
    last_s = {k: int(float(read(os.path.join(static, "region.csv"))[-1][k])) for k in keys}
    last_g = {k: int(float(read(os.path.join(grown, "region.csv"))[-1][k])) for k in keys}
    print(f"static core: {last_s}")
    print(f"grown core:  {last_g}")
    print(f"reflection at 10 mm: max |v_grown - v_static| / incident peak = {reflection:.4f} (target <= 0.01)")
    print(f"energy: booked conversion energy {conversion:.3e} W; balance beyond the static run's "
          f"{balance:.2e} W (target <= 1e-3), W = {W:.4e} J")
    print(f"transmitted at 48 mm (elements, then a particle): max difference / peak = {transmitted:.4f} (reported)")
    if not reflection <= 0.01:
        failures.append(f"reflection {reflection:.4f} > 0.01")
    if not balance <= 1e-3:
        failures.append(f"energy balance {balance:.2e} > 1e-3")
    if last_s != last_g:
        failures.append("the grown region differs from the static core's")


def refinement(a, failures):
    ref = run(a.shard, os.path.join(a.inputs, "growth_bar_prerefined.prm"), a.workdir)
    coarse = run(a.shard, os.path.join(a.inputs, "growth_bar_coarse.prm"), a.workdir)
    hc = grew(coarse, failures)
    hr = read(os.path.join(ref, "history.csv"))
    rc, rr = read(os.path.join(coarse, "region.csv")), read(os.path.join(ref, "region.csv"))
    keys = ("pd_cells", "particles", "tied_particles", "bonds")
    same = len(rc) == len(rr) and all(int(float(x[k])) == int(float(y[k])) for x, y in zip(rc, rr) for k in keys)
    dofs = (int(float(rc[0]["dofs"])), int(float(rc[-1]["dofs"])), int(float(rr[0]["dofs"])), int(float(rr[-1]["dofs"])))
    print(f"region.csv: {len(rc)} and {len(rr)} rows, PD cells, particles, tied, bonds "
          f"{'equal in every row' if same else 'DIFFER'}; dofs {dofs[0]} -> {dofs[1]} (coarse start), "
          f"{dofs[2]} -> {dofs[3]} (pre-refined)")
    if not same:
        failures.append("the refined run's region differs from the pre-refined run's")
    if dofs[1] != dofs[3]:
        failures.append(f"the final meshes differ: {dofs[1]} and {dofs[3]} dofs")
    refined, refined_ref = int(float(hc[-1]["refined_cells"])), int(float(hr[-1]["refined_cells"]))
    print(f"cells refined during the run: {refined} (coarse start), {refined_ref} (pre-refined)")
    if refined <= 0 or refined_ref != 0:
        failures.append(f"refined cells {refined} and {refined_ref}: expected > 0 and 0")
    for name in ("before", "after"):
        pc, pr = probe(coarse, name), probe(ref, name)
        if len(pc) != len(pr) or not pr:
            failures.append(f"probe {name}: rows differ ({len(pc)} and {len(pr)})")
            continue
        d = max(abs(x[1] - y[1]) for x, y in zip(pc, pr)) / max(abs(v) for _, v in pr)
        print(f"probe {name}: max |v_x - v_x(pre-refined)| / peak = {d:.2e} (target <= 1e-3)")
        if not d <= 1e-3:
            failures.append(f"probe {name} differs by {d:.2e} of the peak")
    W = max(abs(float(r["external_work"])) for r in hr)
    e = max(abs(float(x["total_energy"]) - float(y["total_energy"])) for x, y in zip(hc, hr)) / W
    print(f"energy: max |E - E(pre-refined)| = {e:.2e} W (target <= 1e-6), W = {W:.4e} J")
    if len(hc) != len(hr) or not e <= 1e-6:
        failures.append(f"energy differs by {e:.2e} W (rows {len(hc)} and {len(hr)})")


def momentum(a, failures):
    grown = run(a.shard, os.path.join(a.inputs, "growth_free_plate.prm"), a.workdir)
    h = grew(grown, failures)
    p0 = [float(h[0]["momentum_" + c]) for c in "xy"]
    size = sum(x * x for x in p0) ** 0.5
    drift = max(sum((float(r["momentum_" + c]) - p) ** 2 for c, p in zip("xy", p0)) ** 0.5 for r in h) / size
    e0 = float(h[0]["total_energy"])
    balance = max(abs(float(r["total_energy"]) - float(r["conversion_energy"]) - e0) for r in h) / e0
    refined = int(float(h[-1]["refined_cells"]))
    print(f"momentum: |P(0)| = {size:.6e} kg m/s, max |P(t) - P(0)| / |P(0)| = {drift:.2e} (target <= 1e-10)")
    print(f"energy: E(0) = {e0:.6e} J, booked conversion and refinement energy "
          f"{float(h[-1]['conversion_energy']) / e0:.3e} E(0), balance {balance:.2e} E(0) (target <= 1e-3)")
    print(f"cells refined during the run: {refined}")
    if not drift <= 1e-10:
        failures.append(f"momentum drifts by {drift:.2e}")
    if not balance <= 1e-3:
        failures.append(f"energy balance {balance:.2e} > 1e-3")
    if refined <= 0:
        failures.append("no cell was refined during the run")


def impact(a, failures):
    static = run(a.shard, os.path.join(a.inputs, "growth_impact_static.prm"), a.workdir)
    grown = run(a.shard, os.path.join(a.inputs, "growth_impact.prm"), a.workdir)
    hg = grew(grown, failures)
    hs = read(os.path.join(static, "history.csv"))
    figures = {}
    for name, h, folder in (("static", hs, static), ("grown", hg, grown)):
        last = h[-1]
        with open(os.path.join(folder, "run.json")) as f:
            particles = int(json.load(f)["particles"])
        figures[name] = (int(float(last["broken_bonds"])), round(float(last["damaged_fraction"]) * particles), particles)
    (bs, ds, ns), (bg, dg, ng) = figures["static"], figures["grown"]
    eb, ed = abs(bg - bs) / bs, abs(dg - ds) / ds
    print(f"broken bonds at 3 us: static core {bs}, grown {bg} ({eb * 100:.2f} %, target <= 5 %)")
    print(f"damaged particles: static core {ds} of {ns}, grown {dg} of {ng} ({ed * 100:.2f} %, target <= 5 %)")
    print(f"conversion energy booked: {float(hg[-1]['conversion_energy']):.4e} J; "
          f"total energy {float(hg[-1]['total_energy']):.4f} J (static {float(hs[-1]['total_energy']):.4f} J)")
    if not eb <= 0.05:
        failures.append(f"broken bonds differ by {eb * 100:.2f} %")
    if not ed <= 0.05:
        failures.append(f"damaged particles differ by {ed * 100:.2f} %")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--case", choices=("pulse", "impact", "refinement", "momentum"), required=True)
    ap.add_argument("--shard", required=True)
    ap.add_argument("--inputs", required=True)
    ap.add_argument("--workdir", required=True)
    a = ap.parse_args()
    shutil.rmtree(a.workdir, ignore_errors=True)
    os.makedirs(a.workdir)
    failures = []
    {"pulse": pulse, "impact": impact, "refinement": refinement, "momentum": momentum}[a.case](a, failures)
    for f in failures:
        print("FAIL: " + f)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())

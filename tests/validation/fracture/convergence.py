#!/usr/bin/env python3
"""V13 convergence (issue 13): the mode-I branching plate (branching.py) with the correspondence
model at two horizons and two horizon factors, tabulated.

usage: convergence.py --shard SHARD --root SOURCE_ROOT --workdir DIR [--horizons 1e-3,2e-3] [--ms 3,4]
                      [--end-time 20e-6] [--models correspondence]

Each (delta, m) is one branching.py --check run (its band, reach, balance and speed targets; the
dissipated energy is reported, allowed up to 50 %). Exits 1 unless every run passes, the path
angles of all runs agree within 3 degrees and the crack speeds within 15 % of their mean.
"""
import argparse
import json
import os
import subprocess
import sys


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--shard", required=True)
    ap.add_argument("--root", required=True)
    ap.add_argument("--workdir", required=True)
    ap.add_argument("--horizons", default="1e-3,2e-3")
    ap.add_argument("--ms", default="3,4")
    ap.add_argument("--end-time", default="20e-6")
    ap.add_argument("--models", default="correspondence")
    a = ap.parse_args()
    script = os.path.join(os.path.dirname(os.path.abspath(__file__)), "branching.py")
    rows, failed = [], []
    for delta in a.horizons.split(","):
        for m in a.ms.split(","):
            work = os.path.join(a.workdir, f"d{float(delta) * 1e3:g}mm_m{m}")
            r = subprocess.run([sys.executable, script, "--shard", a.shard, "--root", a.root, "--workdir", work,
                                "--horizon", delta, "--m", m, "--end-time", a.end_time, "--models", a.models,
                                "--check", "--dissipated-tolerance", "0.5"], capture_output=True, text=True)
            print(r.stdout, end="")
            if r.returncode != 0:
                failed.append(f"delta {delta}, m {m}: branching.py exit {r.returncode}\n{r.stderr}")
                continue
            with open(os.path.join(work, "results.json")) as f:
                for name, res in json.load(f).items():
                    rows.append((float(delta), float(m), name, res))
    print(f"{'delta [mm]':>10s} {'m':>3s} {'model':15s} {'angle [deg]':>11s} {'speed [m/s]':>11s} {'tip [mm]':>8s} "
          f"{'band':>5s} {'far':>5s} {'D/(GcLt)':>8s}")
    for delta, m, name, r in rows:
        print(f"{delta * 1e3:10g} {m:3g} {name:15s} {r['angle_deg']:11.2f} {r['speed']:11.0f} {r['tip_final'] * 1e3:8.1f} "
              f"{r['band_horizons']:5.2f} {r['far_horizons']:5.2f} {r['dissipated_vs_gc']:8.3f}")
    for name in {n for _, _, n, _ in rows}:
        angles = [r["angle_deg"] for _, _, n, r in rows if n == name]
        speeds = [r["speed"] for _, _, n, r in rows if n == name]
        if max(angles) - min(angles) > 3:
            failed.append(f"{name}: path angles spread over {max(angles) - min(angles):.2f} deg (> 3)")
        mean = sum(speeds) / len(speeds)
        if not all(abs(s / mean - 1) <= 0.15 for s in speeds):
            failed.append(f"{name}: crack speeds {', '.join(f'{s:.0f}' for s in speeds)} m/s differ by more than 15 %")
    for f in failed:
        print("FAILED:", f)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())

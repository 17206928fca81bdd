#!/usr/bin/env python3
"""Right-leg joint angles of `cpg-walk report`'s stride means (curves_*.csv) against Falisse et
al. (2019) (models/normative/falisse2019_adult, model signs): RMS difference in degrees and
Pearson r over 0-100 % of the gait cycle, one row per curves file (issue 30's gait comparison).
Usage: scripts/angles-vs-normative.py REPORT_DIR/curves_A.csv [curves_B.csv ...]"""
import csv, math, os, sys

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
NORM = os.path.join(ROOT, "models", "normative", "falisse2019_adult")
ANGLES = [("hip", "hip_flexion_r", "hip_flexion_deg.csv"), ("knee", "knee_angle_r", "knee_angle_deg.csv"),
          ("ankle", "ankle_angle_r", "ankle_angle_deg.csv"), ("pelvis tilt", "pelvis_tilt", "pelvis_tilt_deg.csv")]


def column(path, name):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return [float(r["percent_gait_cycle"]) for r in rows], [float(r[name]) for r in rows]


def at(xs, ys, x):
    """Linear interpolation of ys(xs) at x."""
    for i in range(1, len(xs)):
        if x <= xs[i]:
            w = (x - xs[i - 1]) / (xs[i] - xs[i - 1])
            return ys[i - 1] + w * (ys[i] - ys[i - 1])
    return ys[-1]


def compare(sim_x, sim_deg, norm_x, norm_deg):
    s = [at(sim_x, sim_deg, x) for x in norm_x]
    rms = math.sqrt(sum((a - b) ** 2 for a, b in zip(s, norm_deg)) / len(s))
    ms, mn = sum(s) / len(s), sum(norm_deg) / len(norm_deg)
    cov = sum((a - ms) * (b - mn) for a, b in zip(s, norm_deg))
    r = cov / math.sqrt(sum((a - ms) ** 2 for a in s) * sum((b - mn) ** 2 for b in norm_deg))
    return rms, r


if len(sys.argv) < 2:
    sys.exit(__doc__)
print("| gait | " + " | ".join(a for a, _, _ in ANGLES) + " |")
print("|---|" + "---|" * len(ANGLES))
for path in sys.argv[1:]:
    cells = []
    for _, coord, norm_file in ANGLES:
        sx, srad = column(path, coord + ".mean")
        nx, ndeg = column(os.path.join(NORM, norm_file), "mean")
        rms, r = compare(sx, [math.degrees(v) for v in srad], nx, ndeg)
        cells.append("%.1f / %.2f" % (rms, r))
    print("| %s | %s |" % (os.path.basename(path)[len("curves_"):-len(".csv")], " | ".join(cells)))

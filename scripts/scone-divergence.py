#!/usr/bin/env python3
"""Time to first 1 deg / 5 deg divergence of the joint angles of two runs of one gait: SCONE's own
`.sto` (sconecmd -e, OpenSim state names `/jointset/J/C/value`) against cpg-walk's
`replay --sto` (SCONE's DOF names `C`). Issue 30, docs/status/i30-scone.md.

    scripts/scone-divergence.py SCONE.sto CPG.sto [--deg 1 5]

Rotational coordinates only (those with a speed and not *_tx/_ty/_tz); cpg-walk's values are
linearly interpolated at SCONE's rows; the window ends where the shorter run ends. The second file
may also be a SCONE `.sto` (its `/jointset/J/C/value` names are read as `C`), to compare two SCONE
runs (docs/status/i30-osimver.md §4)."""
import argparse, bisect, math, sys



def read_sto(path):
    """(labels, rows) of a .sto. Not opensim_common's: that module imports OpenSim, not needed here."""
    lines = open(path).read().splitlines()
    i = lines.index("endheader")
    return lines[i + 1].split("\t"), [[float(x) for x in l.split("\t")] for l in lines[i + 2:] if l]


ap = argparse.ArgumentParser()
ap.add_argument("scone")
ap.add_argument("cpg")
ap.add_argument("--deg", type=float, nargs="+", default=[1.0, 5.0])
a = ap.parse_args()
sl, sr = read_sto(a.scone)
cl, cr = read_sto(a.cpg)
def short(label):
    """SCONE's `/jointset/J/C/value` as `C`; any other label as it is."""
    return label.split("/")[-2] if label.startswith("/jointset/") and label.endswith("/value") else label


ci = {short(l): i for i, l in enumerate(cl)}
pairs = []  # (name, scone column, cpg column)
for i, l in enumerate(sl):
    if l.startswith("/jointset/") and l.endswith("/value"):
        c = l.split("/")[-2]
        if c in ci and not c.endswith(("_tx", "_ty", "_tz")):
            pairs.append((c, i, ci[c]))
if not pairs:
    sys.exit("no joint angle shared by the two files")
ct = [r[0] for r in cr]
end = min(sr[-1][0], ct[-1])
first = {d: None for d in a.deg}
worst = (0.0, "", 0.0)
for r in sr:
    t = r[0]
    if t > end + 1e-12:
        break
    k = min(max(bisect.bisect_left(ct, t), 1), len(ct) - 1)
    t0, t1 = ct[k - 1], ct[k]
    w = 0.0 if t1 == t0 else (t - t0) / (t1 - t0)
    for name, si, cj in pairs:
        v = cr[k - 1][cj] * (1 - w) + cr[k][cj] * w
        e = abs(math.degrees(v - r[si]))
        if e > worst[0]:
            worst = (e, name, t)
        for d in a.deg:
            if first[d] is None and e > d:
                first[d] = (t, name, e)
print(f"{len(pairs)} joint angles, 0-{end:.3f} s; largest |difference| {worst[0]:.2f} deg ({worst[1]} at {worst[2]:.3f} s)")
for d in a.deg:
    f = first[d]
    print(f"first > {d:g} deg: " + ("never" if f is None else f"{f[0]:.3f} s ({f[1]}, {f[2]:.2f} deg)"))

#!/usr/bin/env python3
"""SCONE's own engine (sconecmd + OpenSim 4.6) against cpg-walk on SCONE's published OpenSim gait
and 30 copies of it perturbed by +-0.1 % (issue 30; docs/status/i30-scone.md).

    scripts/scone-perturbed.py --sconecmd /tmp/scone-osim/build/bin/sconecmd [--n 30]
        [--sigma 0.001 | --one-ulp] [--bin target/release/cpg-walk] [--only-scone|--only-cpg]
        [--tsv OUT]

Copy k is tests/fidelity.rs's `perturbed(dir, par, k, 0.001)` (its xorshift64* / Box-Muller stream,
the same seeds 0..29, value and mean columns scaled by 1 + sigma N(0, 1), Rust's `{:e}` text), so
a copy here is bit for bit the copy the test replays. With --one-ulp, copy k is instead the
published file with only parameter line k's value moved up by one ulp (math.nextafter), the
smallest change a parameter can have (docs/status/i30-osimver.md). Each copy runs
    sconecmd -e pK.par -q -l 3          (pK.scone beside it, SCONE's rule for finding the scenario)
from a folder whose models/, init/, controllers/, measures/ are the repository's models/opensim
(a verbatim copy of SCONE's examples3), and
    cpg-walk replay pK.par --scenario "models/opensim/Gait2D - H0918 - OpenSim4.scone" --json
Walked = ran the scenario's max_duration (20 s) without the gait measure ending it early.
sconecmd needs the OpenSim wheel's libraries: `source /tmp/scone-osim/env.sh` first
(scripts/build-scone-opensim.sh writes it). Prints one tab-separated row per copy. Not run by CI
(it needs the SCONE build; about 30 x 15 s of SCONE)."""
import argparse, math, os, re, shutil, subprocess, sys, tempfile, time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OSIM = os.path.join(ROOT, "models", "opensim")
SCENARIO = os.path.join(OSIM, "Gait2D - H0918 - OpenSim4.scone")
PAR = os.path.join(OSIM, "init", "H0918GaitRS2Osim4.par")
M64 = (1 << 64) - 1


class Normal:
    """tests/fidelity.rs `Normal`: xorshift64* uniforms, Box-Muller (cosine branch only)."""

    def __init__(self, seed):
        self.s = (0x9E3779B97F4A7C15 ^ (((seed + 1) * 0xBF58476D1CE4E5B9) & M64)) & M64

    def uniform(self):
        s = self.s
        s ^= s >> 12
        s ^= (s << 25) & M64
        s ^= s >> 27
        self.s = s
        return (float(((s * 0x2545F4914F6CDD1D) & M64) >> 11) + 0.5) / float(1 << 53)

    def next(self):
        u, v = self.uniform(), self.uniform()
        return math.sqrt(-2.0 * math.log(u)) * math.cos(2.0 * math.pi * v)


def rust_exp(v):
    """Rust's `format!("{:e}", v)` for a finite f64: shortest round-trip digits, `d.ddde-N`."""
    from decimal import Decimal
    if v == 0.0:
        return "-0e0" if math.copysign(1.0, v) < 0 else "0e0"
    t = Decimal(repr(abs(v))).as_tuple()
    e = len(t.digits) + t.exponent - 1
    ds = "".join(map(str, t.digits)).rstrip("0")
    out = ds[0] + ("." + ds[1:] if len(ds) > 1 else "") + "e" + str(e)
    assert float(out) == abs(v), (v, out)
    return ("-" if v < 0 else "") + out


def map_values(text, fn):
    """Columns 1 and 2 (value, mean) of each .par line that parse as numbers replaced by
    fn(line index, column, value), written as Rust writes f64."""
    out = []
    for i, line in enumerate(text.splitlines()):
        f = line.split("\t")
        for c in (1, 2):
            if c < len(f):
                try:
                    v = float(f[c].strip())
                except ValueError:
                    continue
                f[c] = rust_exp(fn(i, c, v))
        out.append("\t".join(f))
    return "\n".join(out) + "\n"


def perturbed_text(text, seed, sigma):
    """tests/fidelity.rs `perturbed`: columns 1 and 2 of each line scaled by (1 + sigma N)."""
    rng = Normal(seed)
    return map_values(text, lambda i, c, v: v * (1.0 + sigma * rng.next()))


def one_ulp_text(text, k):
    """The published values with only line k's value (column 1) moved up by one ulp."""
    return map_values(text, lambda i, c, v: math.nextafter(v, math.inf) if (i, c) == (k, 1) else v)


def run_scone(sconecmd, work, name, par_text, extra):
    """sconecmd -e on par_text in `work`: (simulated time [s], fitness, wall [s], cpu [s])."""
    par = os.path.join(work, name + ".par")
    open(par, "w").write(par_text)
    shutil.copy(SCENARIO, os.path.join(work, name + ".scone"))
    t0, c0 = time.time(), os.times()
    r = subprocess.run([sconecmd, "-e", par, "-q", "-l", "3", *extra], cwd=work,
                       capture_output=True, text=True)
    c1 = os.times()
    wall, cpu = time.time() - t0, (c1.children_user - c0.children_user) + (c1.children_system - c0.children_system)
    txt = r.stdout + r.stderr
    sim = re.search(r"simulation time\s*=\s*([-0-9.eE+]+)", txt)
    fit = re.search(r"result\s*=?\s*([-0-9.eE+]+)", txt)
    if r.returncode != 0 or not sim or not fit:
        sys.exit(f"sconecmd on {name} failed ({r.returncode}):\n{txt[-3000:]}")
    return float(sim.group(1)), float(fit.group(1)), wall, cpu, txt


def run_cpg(binary, work, name, par_text):
    """cpg-walk replay: (duration [s], fell, fitness)."""
    import json
    par = os.path.join(work, name + ".cpg.par")
    open(par, "w").write(par_text)
    r = subprocess.run([binary, "replay", par, "--scenario", SCENARIO, "--json",
                        "--out", os.path.join(work, "x.mcap")], capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"cpg-walk replay of {name} failed ({r.returncode}): {r.stderr.strip()}")
    j = json.loads(r.stdout)
    return j["duration_s"], j["fell"], j["fitness"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sconecmd", default="/tmp/scone-osim/build/bin/sconecmd")
    ap.add_argument("--bin", default=os.path.join(ROOT, "target", "release", "cpg-walk"))
    ap.add_argument("--n", type=int, default=30)
    ap.add_argument("--first", type=int, default=0)
    ap.add_argument("--sigma", type=float, default=0.001)
    ap.add_argument("--one-ulp", action="store_true", help="copy k: parameter k moved by one ulp")
    ap.add_argument("--only-scone", action="store_true")
    ap.add_argument("--only-cpg", action="store_true")
    ap.add_argument("--tsv", help="also write the rows here")
    ap.add_argument("--keep", help="keep SCONE's per-copy work folder here")
    a = ap.parse_args()
    text = open(PAR).read()
    work = a.keep or tempfile.mkdtemp(prefix="scone-perturbed-")
    os.makedirs(work, exist_ok=True)
    for d in ("models", "init", "controllers", "measures"):
        link = os.path.join(work, d)
        if not os.path.exists(link):
            os.symlink(os.path.join(OSIM, d), link)
    head = "copy\tscone_walked\tscone_t_s\tscone_fitness\tscone_wall_s\tscone_cpu_s\tcpg_walked\tcpg_t_s\tcpg_fitness"
    rows = [head]
    print(head, flush=True)
    tally = [0, 0]
    for k in range(a.first, a.first + a.n):
        pt = one_ulp_text(text, k) if a.one_ulp else perturbed_text(text, k, a.sigma)
        row = [str(k)]
        if not a.only_cpg:
            t, fit, wall, cpu, _ = run_scone(a.sconecmd, work, f"p{k}", pt, [])
            walked = t >= 20.0 - 1e-9
            tally[0] += walked
            row += [str(int(walked)), f"{t:.3f}", f"{fit:.6g}", f"{wall:.1f}", f"{cpu:.1f}"]
        else:
            row += ["", "", "", "", ""]
        if not a.only_scone:
            t, fell, fit = run_cpg(a.bin, work, f"p{k}", pt)
            tally[1] += not fell
            row += [str(int(not fell)), f"{t:.3f}", f"{fit:.6g}"]
        else:
            row += ["", "", ""]
        rows.append("\t".join(row))
        print(rows[-1], flush=True)
    how = "one ulp" if a.one_ulp else f"sigma {a.sigma}"
    print(f"# walked 20 s: SCONE {tally[0]} of {a.n}, cpg-walk {tally[1]} of {a.n} ({how})")
    if a.tsv:
        open(a.tsv, "w").write("\n".join(rows) + "\n")
    if not a.keep:
        shutil.rmtree(work)


if __name__ == "__main__":
    main()

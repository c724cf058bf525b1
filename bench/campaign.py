"""Accuracy and interval coverage of a campaign: per method x estimator x parameter, the
worst and mean error over a `grapple batch` output and the 95 % interval coverage with its
binomial uncertainty (Wilson score interval, 95 %).

usage: python bench/campaign.py OUT_DIR [--markdown]

Reads OUT_DIR/summary (the Hive-partitioned per-recording summary table). Errors are
stated per kind of parameter: mass and principal inertias in % of their true value, the
centroid in mm (|error| of each component), products of inertia in % of the largest
principal inertia. A lane "covers" a parameter on a recording when |mean - truth| <= ci95.

A second table compares each method's `ls-physical` lane with its `ls` lane (docs/design.md
section 14): per parameter, on how many recordings the physical lane is further from the
truth than LS by more than LS's own 95 % half-width, and the worst such excess in
half-widths.
"""
import math
import sys
from collections import defaultdict

import pyarrow.dataset as ds

PRINCIPAL = {"Ixx", "Iyy", "Izz"}
PRODUCTS = {"Ixy", "Ixz", "Iyz"}


def wilson(k, n, z=1.96):
    """95 % Wilson score interval of a binomial proportion k/n."""
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (c - h, c + h)


def error(param, mean, truth, largest):
    """The error of one parameter in its kind's measure (see the module docs), and its unit."""
    if param == "m" or param in PRINCIPAL:
        return 100 * abs(mean - truth) / abs(truth), "%"
    if param in PRODUCTS:
        return 100 * abs(mean - truth) / largest, "% of max principal"
    return 1000 * abs(mean - truth), "mm"


def main():
    out = sys.argv[1]
    t = ds.dataset(f"{out}/summary", format="parquet", partitioning="hive").to_table()
    rows = t.to_pylist()
    largest = defaultdict(float)
    for r in rows:
        if r["parameter"] in PRINCIPAL and r["truth"] is not None:
            key = r["recording"]
            largest[key] = max(largest[key], abs(r["truth"]))
    acc = defaultdict(lambda: {"err": [], "cov": 0, "n_ci": 0, "phys": 0, "n": 0, "z": []})
    for r in rows:
        if r["truth"] is None:
            continue
        key = (r["method"], r["estimator"], r["parameter"])
        e, unit = error(r["parameter"], r["mean"], r["truth"], largest[r["recording"]])
        a = acc[key]
        a["unit"] = unit
        a["err"].append((e, r["recording"]))
        a["n"] += 1
        a["phys"] += r["physical"] == "yes"
        if r["ci95"] is not None and math.isfinite(r["ci95"]):
            a["n_ci"] += 1
            a["cov"] += abs(r["mean"] - r["truth"]) <= r["ci95"]
            if r["ci95"] > 0:
                a["z"].append((r["mean"] - r["truth"]) / r["ci95"])
    order = ["m", "ax", "ay", "az", "Ixx", "Ixy", "Ixz", "Iyy", "Iyz", "Izz"]
    print("| method | estimator | parameter | n | worst | mean | unit | 95 % coverage [Wilson 95 %] | error / half-width: mean, rms | physical |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for key in sorted(acc, key=lambda k: (k[0], k[1], order.index(k[2]) if k[2] in order else 99)):
        a = acc[key]
        errs = [e for e, _ in a["err"]]
        worst = max(a["err"])
        if a["n_ci"]:
            lo, hi = wilson(a["cov"], a["n_ci"])
            cov = f"{100 * a['cov'] / a['n_ci']:.0f} % [{100 * lo:.0f}, {100 * hi:.0f}] of {a['n_ci']}"
        else:
            cov = "no interval"
        z = a["z"]
        zs = f"{sum(z) / len(z):+.2f}, {math.sqrt(sum(x * x for x in z) / len(z)):.2f}" if z else "-"
        print(
            f"| {key[0]} | {key[1]} | {key[2]} | {a['n']} | {worst[0]:.3g} ({worst[1]}) | "
            f"{sum(errs) / len(errs):.3g} | {a['unit']} | {cov} | {zs} | {a['phys']}/{a['n']} |"
        )
    physical_against_ls(rows)


def physical_against_ls(rows):
    """The `ls-physical` lane against `ls`, per method and parameter (module docs)."""
    lanes = {(r["recording"], r["method"], r["estimator"], r["parameter"]): r for r in rows}
    worse = defaultdict(lambda: {"n": 0, "beyond": 0, "worst": -math.inf, "at": ""})
    for (rec, method, est, param), p in lanes.items():
        ls = lanes.get((rec, method, "ls", param))
        if est != "ls-physical" or ls is None or p["truth"] is None or ls["ci95"] is None:
            continue
        excess = (abs(p["mean"] - p["truth"]) - abs(ls["mean"] - ls["truth"])) / ls["ci95"]
        w = worse[(method, param)]
        w["n"] += 1
        w["beyond"] += excess > 1.0
        if excess > w["worst"]:
            w["worst"], w["at"] = excess, rec
    if not worse:
        return
    order = ["m", "ax", "ay", "az", "Ixx", "Ixy", "Ixz", "Iyy", "Iyz", "Izz"]
    print()
    print("| method | parameter | n | physical further than LS + LS half-width | worst (|phys err| - |LS err|) / LS half-width |")
    print("|---|---|---|---|---|")
    for (method, param) in sorted(worse, key=lambda k: (k[0], order.index(k[1]) if k[1] in order else 99)):
        w = worse[(method, param)]
        print(f"| {method} | {param} | {w['n']} | {w['beyond']} | {w['worst']:+.3g} ({w['at']}) |")


if __name__ == "__main__":
    main()

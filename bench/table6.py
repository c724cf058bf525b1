"""Formats the JSON outputs of bench/table6.sh as per-parameter error rows."""
import json
import sys

d = sys.argv[1]
paper = {
    "paper-3dof": {"contact": {"m": 2.57, "a": 3, "Ixx": 1.8, "Iyy": 0.75, "Izz": 2.5},
                   "momentum": {"m": 14.2, "a": 9.6, "Ixx": 98, "Iyy": 34, "Izz": 48}},
    "paper-7dof": {"contact": {"m": 2.02, "a": 0.8, "Ixx": 1.12, "Iyy": 0.67, "Izz": 0.47},
                   "momentum": {"m": 3.94, "a": 16, "Ixx": 62.8, "Iyy": 11.06, "Izz": 27.32}},
}
main_axis = {"paper-3dof": "ax", "paper-7dof": "ay"}


def get(data, method, est, p):
    return next(r for r in data["summary"]
                if r["method"] == method and r["estimator"] == est and r["parameter"] == p)


for sc in ["paper-3dof", "paper-7dof"]:
    for method in ["contact", "momentum"]:
        print(f"\n{sc} {method}: |error| % for seeds 1 2 3 (a: main axis % / worst component mm)")
        print(f"{'param':6} {'paper':>6} | {'paper cfg rls-apsa':>30} | {'paper cfg rls':>30} | {'grapple ls':>30}")
        for p in ["m", "a", "Ixx", "Iyy", "Izz", "prod"]:
            cells = []
            for pr, est in [("paper", "rls-apsa"), ("paper", "rls"), ("grapple", "ls")]:
                vals = []
                for seed in [1, 2, 3]:
                    data = json.load(open(f"{d}/{sc}-{seed}-{pr}.json"))
                    if p == "a":
                        v = abs(get(data, method, est, main_axis[sc])["error_percent"])
                        mm = max(abs(get(data, method, est, c)["error_abs"]) * 1e3 for c in ["ax", "ay", "az"])
                        vals.append(f"{v:.1f}/{mm:.1f}")
                    elif p == "prod":
                        vals.append(f"{max(abs(get(data, method, est, c)['error_percent']) for c in ['Ixy', 'Ixz', 'Iyz']):.2f}")
                    else:
                        vals.append(f"{abs(get(data, method, est, p)['error_percent']):.2f}")
                cells.append(" ".join(vals))
            print(f"{p:6} {str(paper[sc][method].get(p, '-')):>6} | {cells[0]:>30} | {cells[1]:>30} | {cells[2]:>30}")

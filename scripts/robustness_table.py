#!/usr/bin/env python3
"""Tables of scripts/robustness_comparison.sh, in Markdown.

    python3 scripts/robustness_table.py RUNS_DIR ENV...

For each environment: the normalised scores of RORL and LUC (mean ± population std over the
seeds of each checkpoint's mean over episodes, and the seeds' own means) under `luc bench ood`'s
conditions and `luc bench attack --mode min_Q`'s budgets; then the certificate's Definition 2
violation rates (the fraction of rollouts from D ∩ G that leave G), without perturbation
(def2.reliable) and under each Table 5 level (def2.perturbed), with each run's Clopper-Pearson
interval, and the threshold c each checkpoint's certificate used.
"""
import json
import os
import statistics
import sys

ALGOS = ("rorl", "luc")


def mean_sd(xs):
    if not xs:
        return "—"
    sd = statistics.pstdev(xs) if len(xs) > 1 else 0.0
    return f"{statistics.mean(xs):.1f} ± {sd:.1f} (" + ", ".join(f"{x:.1f}" for x in xs) + ")"


def score_table(path, what):
    t = json.load(open(path))
    cols = t["agents"]
    print(f"\n{what} ({t['episodes']} episodes per cell, episode k reset with seed {t['seed']} + k):\n")
    print("| condition | " + " | ".join(a.upper() for a in ALGOS) + " |")
    print("|---|" + "---|" * len(ALGOS))
    for label, row in zip(t["rows"], t["cells"]):
        cells = []
        for algo in ALGOS:
            xs = [c["mean_normalized"] for name, c in zip(cols, row) if name.startswith(algo + "-")]
            cells.append(mean_sd(xs))
        print(f"| {label} | " + " | ".join(cells) + " |")


def certificate_table(runs, env):
    reports = {}
    for name in sorted(os.listdir(runs)):
        prefix = env + "-"
        if not (name.startswith(prefix) and "-cert-p" in name):
            continue
        p = os.path.join(runs, name, "report.json")
        if not os.path.exists(p):
            continue
        run, level = name[len(prefix):].split("-cert-p")
        reports[(run, level)] = json.load(open(p))
    if not reports:
        return
    levels = sorted({lv for _, lv in reports})
    runs_ = sorted({r for r, _ in reports}, key=lambda r: (ALGOS.index(r.split("-")[0]), r))

    def rate(claim, recovery=None):
        iv = claim.get("interval")
        if claim.get("estimate") is None or iv is None:
            return None, "—"
        txt = f"{claim['estimate']:.2f} [{iv['lo']:.2f}, {iv['hi']:.2f}]"
        exits = claim.get("evidence", {}).get("first_exit_times", {})
        if exits.get("median") is not None:
            txt += f", exit t̃ {exits['median']:g}"
        if recovery is not None and recovery.get("estimate") is not None:
            ev = recovery.get("evidence", {})
            txt += f", back {recovery['estimate']:.2f} of {ev.get('excursions', '?')}"
        return claim["estimate"], txt

    print("\nCertificate, Definition 2: the violation rate (the fraction of rollouts from D ∩ G that "
          "leave G) with its 95 % Clopper-Pearson interval, the median first-exit step t̃ of those that "
          "leave, and under perturbation the fraction of excursions out of G that return (def2.recovery, "
          "Fig. 3); each checkpoint's own c:\n")
    head = ["run", "c", "def2.reliable"] + [f"def2.perturbed level {lv}" for lv in levels]
    print("| " + " | ".join(head) + " |")
    print("|---|" + "---|" * (len(head) - 1))
    means = {a: {k: [] for k in ["reliable"] + levels} for a in ALGOS}
    exits = {a: {k: [] for k in ["reliable"] + levels} for a in ALGOS}

    def median_exit(claim):
        return claim.get("evidence", {}).get("first_exit_times", {}).get("median")
    for run in runs_:
        algo = run.split("-")[0]
        first = reports.get((run, levels[0]))
        cells = [run]
        if first is None:
            cells += ["—", "—"]
        else:
            cells.append(f"{first['threshold']['c']:.4g}")
            est, txt = rate(first["claims"]["def2.reliable"])
            cells.append(txt)
            if est is not None:
                means[algo]["reliable"].append(est)
            if median_exit(first["claims"]["def2.reliable"]) is not None:
                exits[algo]["reliable"].append(median_exit(first["claims"]["def2.reliable"]))
        for lv in levels:
            r = reports.get((run, lv))
            if r is None:
                cells.append("—")
                continue
            est, txt = rate(r["claims"]["def2.perturbed"], r["claims"].get("def2.recovery"))
            cells.append(txt)
            if est is not None:
                means[algo][lv].append(est)
            if median_exit(r["claims"]["def2.perturbed"]) is not None:
                exits[algo][lv].append(median_exit(r["claims"]["def2.perturbed"]))
        print("| " + " | ".join(cells) + " |")
    for algo in ALGOS:
        cells = [f"**{algo.upper()} mean**", ""]
        for k in ["reliable"] + levels:
            xs, ts = means[algo][k], exits[algo][k]
            txt = f"{statistics.mean(xs):.2f}" if xs else "—"
            if ts:
                txt += f", exit t̃ {statistics.mean(ts):.1f}"
            cells.append(txt)
        print("| " + " | ".join(cells) + " |")


def main():
    if len(sys.argv) < 3:
        sys.exit("usage: robustness_table.py RUNS_DIR ENV...")
    runs = sys.argv[1]
    for env in sys.argv[2:]:
        print(f"\n### {env}-medium-expert")
        for kind, what in (("ood", "Table 2 layout: Table 5 state perturbations"),
                           ("minq", "App. B.1: min_Q attack, budget ε")):
            p = os.path.join(runs, f"{env}-{kind}", "table.json")
            if os.path.exists(p):
                score_table(p, what)
            else:
                print(f"\n{what}: {p} is missing")
        certificate_table(runs, env)


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""Storm against luc on the same DRN files, in one run: Definition 2 end to end.

    .native/venv/bin/python scripts/bench_storm.py LUC_BINARY --fixtures F.json ... [--repeats K]

For each `luc-mdp/1` fixture (the bench instances of N states are written by
`LUC_BENCH_PEAK=write:N:FILE cargo bench --bench check`), `LUC_BINARY export --format drn` writes the
chain induced by its policy once; then, on that one file,

* Storm (stormpy, in this process): `build_model_from_drn` (parse + build, doubles or exact
  rationals as the file's header says) and `model_checking` of P>=1 [ G "reliable" ], the verdict
  reduced over the initial states;
* luc: the whole command `LUC_BINARY check FILE.drn --gamma γ --threshold c --format json`
  (process start, read, parse, build, every claim of the exact certificate, render), its
  certificate's `def2.reliable` verdict compared with Storm's.

Each is timed `--repeats` times (default 3) and the median reported, with the ratio luc / Storm.
Storm's time excludes the Python start and the stormpy import (done once, before); luc's includes
its process start. A disagreement between the verdicts is an error (exit 1).
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

PROPERTY = 'P>=1 [ G "reliable" ]'


def storm(path, exact):
    import stormpy

    t0 = time.perf_counter()
    model = stormpy.build_model_from_drn[stormpy.Rational if exact else float](path)
    t1 = time.perf_counter()
    prop = stormpy.parse_properties(PROPERTY)[0]
    result = stormpy.model_checking(model, prop)
    holds = all(result[s] for s in model.initial_states)
    t2 = time.perf_counter()
    return t1 - t0, t2 - t1, holds, model.nr_states, model.nr_transitions


def luc(binary, path, gamma, threshold):
    t0 = time.perf_counter()
    out = subprocess.run(
        [binary, "check", path, "--gamma", str(gamma), "--threshold", str(threshold), "--format", "json"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    t = time.perf_counter() - t0
    if out.returncode not in (0, 1):
        raise RuntimeError(f"luc check {path}: exit {out.returncode}: {out.stderr.decode()}")
    cert = json.loads(out.stdout)
    return t, cert["claims"]["def2.reliable"]["holds"]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("luc", help="the luc binary (a release build)")
    ap.add_argument("--fixtures", nargs="+", required=True, help="luc-mdp/1 fixtures")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--dir", help="where the DRN files go (default: a temporary directory)")
    args = ap.parse_args()
    import stormpy

    tmp = None
    if args.dir is None:
        tmp = tempfile.TemporaryDirectory()
        args.dir = tmp.name
    rows = []
    for fx in args.fixtures:
        with open(fx, encoding="utf-8") as f:
            raw = json.load(f)
        gamma, threshold = raw["gamma"], raw["threshold"]
        del raw
        drn = os.path.join(args.dir, os.path.splitext(os.path.basename(fx))[0] + ".drn")
        subprocess.run([args.luc, "export", "--format", "drn", fx, "-o", drn], check=True)
        with open(drn, encoding="ascii") as f:
            exact = "arithmetic: exact" in f.readline()
        size = os.path.getsize(drn)
        s_build, s_check, s_total, l_total = [], [], [], []
        for _ in range(args.repeats):
            b, c, s_holds, n, nt = storm(drn, exact)
            s_build.append(b)
            s_check.append(c)
            s_total.append(b + c)
            t, l_holds = luc(args.luc, drn, gamma, threshold)
            l_total.append(t)
            if s_holds != l_holds:
                print(f"{drn}: Storm says {s_holds}, luc's def2.reliable says {l_holds}", file=sys.stderr)
                return 1
        med = statistics.median
        rows.append((n, nt, size, med(s_build), med(s_check), med(s_total), med(l_total), s_holds))
        print(f"done {fx}", file=sys.stderr)
    print(f"stormpy {stormpy.__version__}, luc {args.luc}, median of {args.repeats}")
    print()
    print("| states | transitions | DRN size | Storm parse+build (s) | Storm check (s) | Storm total (s) | luc check end to end (s) | luc / Storm | Def. 2 |")
    print("|---|---|---|---|---|---|---|---|---|")
    for n, nt, size, b, c, st, lt, holds in rows:
        print(
            f"| {n:,} | {nt:,} | {size / 1e6:.1f} MB | {b:.3f} | {c:.3f} | {st:.3f} | {lt:.3f} | {lt / st:.2f} | {'holds' if holds else 'fails'} (both) |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""The peer of `luc lp --solver highs`: HiGHS through highspy on the same LP.

    .native/venv/bin/python scripts/bench_lp_highspy.py DIR [--method simplex|ipm|pdlp] [--tol T]

DIR is the folder `luc lp FIXTURE --mps DIR` wrote: optimal.mps and, when luc solves it,
reliable.mps, the f64 problems luc hands to HiGHS (minimise -r.x, flow rows = rho0, zeta rows <= 0,
x >= 0). Each is read (timed apart) and solved with the options luc sets: the method (luc's
`--highs-method auto` is ipm below 20000 variables and pdlp from there on: pass the same), the
primal and dual feasibility and PDLP optimality tolerances T (default 1e-10, luc's), nothing
printed. Prints one line per LP:
the read time, the solve time (`Highs.run`), the status, the iterations and the LP value (the
negated objective, luc's `value`). highspy is pinned by scripts/native.sh (component highspy).
"""
import argparse
import importlib.metadata
import os
import sys
import time

import highspy


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("dir")
    ap.add_argument("--method", default="simplex", choices=["simplex", "ipm", "pdlp"])
    ap.add_argument("--tol", type=float, default=1e-10)
    a = ap.parse_args()
    total = 0.0
    for name in ("optimal", "reliable"):
        path = os.path.join(a.dir, f"{name}.mps")
        if not os.path.exists(path):
            continue
        h = highspy.Highs()
        h.setOptionValue("output_flag", False)
        t0 = time.perf_counter()
        status = h.readModel(path)
        t_read = time.perf_counter() - t0
        if status == highspy.HighsStatus.kError:
            print(f"error: {path}: highspy could not read it", file=sys.stderr)
            return 2
        h.setOptionValue("solver", a.method)
        h.setOptionValue("primal_feasibility_tolerance", a.tol)
        h.setOptionValue("dual_feasibility_tolerance", a.tol)
        h.setOptionValue("pdlp_optimality_tolerance", max(a.tol, 1e-10))
        t0 = time.perf_counter()
        h.run()
        t_solve = time.perf_counter() - t0
        total += t_solve
        info = h.getInfo()
        its = info.simplex_iteration_count + max(info.ipm_iteration_count, 0) \
            + max(info.crossover_iteration_count, 0) + max(info.pdlp_iteration_count, 0)
        print(
            f"{name}: read {t_read:.3f} s, solve {t_solve:.3f} s, "
            f"{h.modelStatusToString(h.getModelStatus())}, {its} iterations, "
            f"value {-info.objective_function_value:.12g}"
        )
    print(f"highspy {importlib.metadata.version('highspy')}: solve total {total:.3f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())

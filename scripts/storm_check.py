#!/usr/bin/env python3
"""Checks `luc export --format prism` and `--format drn` models with Storm (stormpy): Definition 2
holds iff P>=1 [ G "reliable" ] holds in every initial state of the exported chain.

    storm_check.py MODEL.pm|MODEL.drn [...]        one line per model; exit 0 all hold, 1 some fail
    storm_check.py --manifest M.json --out R.json  batch mode of tests/storm.rs

The manifest is {"models": [{"id": ..., "file": ..., "exact": true|false}, ...]}; the result is
{"stormpy": VERSION, "results": [{"id", "holds", "initial", "violating"} or {"id", "error"}]},
states given as values of the PRISM variable `s` (a DRN file's state numbers, which are the same).
Exact exports (header "arithmetic: exact") are built with Storm's exact rationals, f64 exports
with doubles: a DRN file through `build_model_from_drn[stormpy.Rational]` (the untyped call
builds doubles whatever `@value_type` says). The verdict is read per initial state
from the qualitative result of the raw formula: stormpy ignores a `filter(...)` around a property,
so the reduction over the initial states ("forall") is done here.
"""

import argparse
import json
import sys

PROPERTY = 'P>=1 [ G "reliable" ]'
HEADER = "// luc-export prism/1"
DRN_HEADER = "// luc-export drn/1"


def check_drn(path, exact):
    """Returns (holds, initial, violating) for one DRN export."""
    import stormpy

    value_type = stormpy.Rational if exact else float
    model = stormpy.build_model_from_drn[value_type](path)
    props = stormpy.parse_properties(PROPERTY)
    result = stormpy.model_checking(model, props[0])
    initial = sorted(int(s) for s in model.initial_states)
    violating = [s for s in initial if not result[s]]
    return not violating, initial, violating


def check(path, exact=None):
    """Returns (holds, initial, violating) for one exported model."""
    import stormpy

    with open(path, encoding="ascii") as f:
        first = f.readline()
    if first.startswith(DRN_HEADER):
        return check_drn(path, "arithmetic: exact" in first if exact is None else exact)
    if exact is None:
        if not first.startswith(HEADER):
            raise ValueError(f"{path}: not a luc PRISM or DRN export (no `{HEADER}` header)")
        exact = "arithmetic: exact" in first
    program = stormpy.parse_prism_program(path)
    props = stormpy.parse_properties(PROPERTY, program)
    options = stormpy.BuilderOptions(props)
    options.set_build_state_valuations()
    value_type = stormpy.Rational if exact else float
    model = stormpy.build_model[value_type](program, options=options)
    result = stormpy.model_checking(model, props[0])
    var = program.get_module("induced").get_integer_variable("s").expression_variable
    valuations = model.state_valuations
    initial, violating = [], []
    for state in model.initial_states:
        s = valuations.get_int64_value(state, var)
        initial.append(s)
        if not result[state]:
            violating.append(s)
    initial.sort()
    violating.sort()
    return not violating, initial, violating


def batch(manifest, out):
    import stormpy

    with open(manifest, encoding="utf-8") as f:
        models = json.load(f)["models"]
    results = []
    for m in models:
        try:
            holds, initial, violating = check(m["file"], m.get("exact"))
            results.append({"id": m["id"], "holds": holds, "initial": initial, "violating": violating})
        except Exception as e:  # reported per model, compared by the caller
            results.append({"id": m["id"], "error": f"{type(e).__name__}: {e}"})
    with open(out, "w", encoding="utf-8") as f:
        json.dump({"stormpy": stormpy.__version__, "results": results}, f)
    return 0


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("models", nargs="*", help="exported .pm or .drn files")
    ap.add_argument("--manifest", help="batch mode: a JSON manifest of models")
    ap.add_argument("--out", help="batch mode: where the JSON results go")
    args = ap.parse_args()
    if args.manifest:
        if not args.out:
            ap.error("--manifest needs --out")
        return batch(args.manifest, args.out)
    if not args.models:
        ap.error("give exported models or --manifest")
    code = 0
    for path in args.models:
        try:
            holds, initial, violating = check(path)
        except Exception as e:
            print(f"{path}: error: {type(e).__name__}: {e}", file=sys.stderr)
            return 2
        init = ", ".join(f"s={s}" for s in initial)
        if holds:
            print(f"{path}: Definition 2 holds: {PROPERTY} in all {len(initial)} initial states ({init})")
        else:
            bad = ", ".join(f"s={s}" for s in violating)
            print(f"{path}: Definition 2 fails: {PROPERTY} is false in initial states {bad} (of {init})")
            code = 1
    return code


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env bash
# One training run of the experiment scripts (learning_evidence.sh, robustness_comparison.sh) at
# the cpu-small preset and one libtorch thread: started, or resumed from the checkpoint a killed
# run left; OUT/done marks a finished run, which is then skipped. The run's output goes to OUT.log.
#
#   scripts/train_run.sh LUC ENV ALGO SEED DATASET OUT
#
# OVERRIDES (optional): space-separated FIELD=VALUE pairs applied to the preset's configuration
# (`luc train --print-config` names the fields; VALUE is read as JSON, e.g. num_qs=10
# policy_lr=1e-4 q_ood_uncertainty_reg=3); the run then trains from OUT.config.json.
set -euo pipefail
luc=$1 env=$2 algo=$3 seed=$4 data=$5 out=$6
[ -f "$out/done" ] && exit 0
preset=(--env "$env" --algo "$algo" --preset cpu-small --seed "$seed")
if [ -f "$out/checkpoint.safetensors" ]; then
    "$luc" train --dataset "$data" --threads 1 --out "$out" --resume
elif [ -n "${OVERRIDES:-}" ]; then
    mkdir -p "$(dirname "$out")"
    "$luc" train "${preset[@]}" --dataset "$data" --print-config |
        python3 -c '
import json, sys
c = json.load(sys.stdin)
for kv in sys.argv[1:]:
    k, _, v = kv.partition("=")
    if k not in c:
        sys.exit(f"OVERRIDES: {k!r} is not a configuration field")
    c[k] = json.loads(v)
json.dump(c, sys.stdout, indent=2)
' $OVERRIDES >"$out.config.json"
    "$luc" train --config "$out.config.json" --dataset "$data" --threads 1 --out "$out"
else
    "$luc" train "${preset[@]}" --dataset "$data" --threads 1 --out "$out"
fi >"$out.log" 2>&1
touch "$out/done"

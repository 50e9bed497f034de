#!/usr/bin/env bash
# One training run of the experiment scripts (learning_evidence.sh, robustness_comparison.sh) at
# the cpu-small preset and one libtorch thread: started, or resumed from the checkpoint a killed
# run left; OUT/done marks a finished run, which is then skipped. The run's output goes to OUT.log.
#
#   scripts/train_run.sh LUC ENV ALGO SEED DATASET OUT
set -euo pipefail
luc=$1 env=$2 algo=$3 seed=$4 data=$5 out=$6
[ -f "$out/done" ] && exit 0
if [ -f "$out/checkpoint.safetensors" ]; then
    "$luc" train --dataset "$data" --threads 1 --out "$out" --resume
else
    "$luc" train --env "$env" --dataset "$data" --algo "$algo" --preset cpu-small \
        --seed "$seed" --threads 1 --out "$out"
fi >"$out.log" 2>&1
touch "$out/done"

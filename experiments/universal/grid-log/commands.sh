#!/bin/bash
# Session 23's fine-tunes of the shipped universal2 on universal2 itself with grid_log (README.md
# here): the one change of session 20's recipe not yet run alone. Not what ships.
# Run from the repository root; the two fine-tunes side by side, one core each.
set -e
OUT=${OUT:-runs/universal2-grid-log}
TRUTH=${TRUTH:-runs/universal-truth}
HERE=experiments/universal/grid-log
export PYTHONPATH=.
# 4 000 validation groups (50 s, 66 redrawn) and 120 000 training groups (1 568 s on both cores
# beside the truth's simulation, 2 079 redrawn): session 18's data recipe with grid_log on.
esojax generate plant=universal2 split=validation n=4000 seed=0 group=8 grid_share=0.5 grid_log=true \
  out=$OUT/val progress=false
esojax generate plant=universal2 split=train n=120000 seed=4 group=8 grid_share=0.5 log_share=0.8 grid_log=true \
  out=$OUT/tr progress=false
# Session 18's fine-tune recipe from the shipped universal2, 35 minutes, training seeds 0 and 1.
for seed_core in "0 0" "1 1"; do
  set -- $seed_core
  taskset -c $2 esojax train plant=universal2 model=lean data=$OUT/tr validation=$OUT/val \
    init=esojax/pretrained/universal2 lr=3e-4 batch_size=32 epochs=10 max_seconds=2100 fill_budget=true \
    rank_weight=2.0 schedule=cosine loss=log_mse calibration_systems=0 progress=false seed=$1 \
    out=$OUT/train_seed$1 &
done
wait
E="shipped grid_log=$OUT/train_seed0/estimator grid_log_seed1=$OUT/train_seed1/estimator"
python experiments/universal/broad/score.py --truth $TRUTH --out $HERE/seed7.json --estimators $E \
  --ensembles grid_log+grid_log_seed1 shipped+grid_log \
  --families ns benchmarks.plants.friction_arm:FRICTION_ARM benchmarks.plants.ship_heading:SHIP_HEADING

#!/bin/bash
# The keep_diverged experiment of session 17 (README.md here). Not what ships.
# LOG: the session-16 split of 148 136 groups (seed 1, log_share=0.5; ../slow/commands.sh);
# FIT: the session-15 fit, whose validation split every universal2 fine-tune is measured on.
set -e
LOG=${LOG:-runs/universal2-slow/log-data}
FIT=${FIT:-runs/universal2-fit}
OUT=${OUT:-runs/universal2-diverged}
# 120 000 groups (seed 2) that keep a final loop that diverged, its criteria inf: 1 866 s.
esojax generate plant=universal2 split=train n=120000 seed=2 group=8 grid_share=0.5 log_share=0.5 \
  keep_diverged=true out=$OUT/kd-data progress=false
python -c "from esojax import data; data.concatenate(['$LOG', '$OUT/kd-data'], '$OUT/data')"
# From the shipped universal2 (init=pretrained), 35 minutes on both (268 136 groups): 10 epochs.
esojax train plant=universal2 model=lean data=$OUT/data validation=$FIT/data init=pretrained \
  out=$OUT/train lr=3e-4 batch_size=32 epochs=8 max_seconds=2100 fill_budget=true rank_weight=2.0 \
  schedule=cosine loss=log_mse calibration_systems=0 progress=false
# Its zero-shot regret, with the blur the shipped one records (smooth 0.75 in estimator.json):
python benchmarks/universal.py --universal2 $OUT/train/estimator --families ns \
  benchmarks.plants.friction_arm:FRICTION_ARM --out results.json

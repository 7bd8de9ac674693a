#!/bin/bash
# The censored-label experiment of session 18 (README.md here): slow observers drawn far more
# often, the final loops that diverged kept (criteria inf), against a control trained on the same
# split less those samples. Not what ships unless README.md says so.
set -e
OUT=${OUT:-runs/universal2-censored}
HERE=$(dirname "$0")
# The 55-minute fit's validation split (seed 0), made again: 7 406 groups, 99.5 s.
esojax generate plant=universal2 split=validation n=7406 seed=0 group=8 grid_share=0.5 \
  out=$OUT/val progress=false
# 120 000 groups (seed 3), four fifths of the off-grid Λ log-uniform in |λ|, diverged loops kept.
esojax generate plant=universal2 split=train n=120000 seed=3 group=8 grid_share=0.5 log_share=0.8 \
  keep_diverged=true out=$OUT/kd progress=false
# The control: the same split less every sample in which a final loop diverged.
python $HERE/drop_diverged.py $OUT/kd $OUT/ctl
# Both fine-tunes from the shipped universal2 at once, one core each, the same recipe and seed.
common="plant=universal2 model=lean validation=$OUT/val init=pretrained lr=3e-4 batch_size=32 epochs=10 \
 max_seconds=2700 fill_budget=true rank_weight=2.0 schedule=cosine loss=log_mse calibration_systems=0 progress=false"
taskset -c 0 esojax train $common data=$OUT/kd out=$OUT/train-kd &
taskset -c 1 esojax train $common data=$OUT/ctl out=$OUT/train-ctl &
wait

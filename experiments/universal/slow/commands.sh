#!/bin/bash
# How the universal2 estimator of session 16 was made (experiments/universal/slow/README.md).
# FIT: the directory of `esojax fit plant=universal2 minutes=55 init=universal` (session 15), whose
# data/ holds the switched family's splits (seed 0) and whose estimator shipped in session 15.
set -e
FIT=${FIT:-runs/universal2-fit}
OUT=${OUT:-runs/universal2-slow}
# 148 136 more groups, seed 1, half the off-grid Λ log-uniform in |λ| (docs/method.md §3.1): 1 654 s.
esojax generate plant=universal2 split=train n=148136 seed=1 group=8 grid_share=0.5 log_share=0.5 \
  out=$OUT/log-data progress=false
python -c "from esojax import data; data.concatenate(['$FIT/data', '$OUT/log-data'], '$OUT/data')"
# From the session-15 estimator (init=pretrained), 40 minutes on both (296 272 groups), validated
# on the fit's validation split: 10 epochs, best at the last.
esojax train plant=universal2 model=lean data=$OUT/data validation=$FIT/data init=pretrained \
  out=$OUT/train lr=3e-4 batch_size=32 epochs=10 max_seconds=2400 fill_budget=true rank_weight=2.0 \
  schedule=cosine loss=log_mse progress=false
# Then: copy $OUT/train/estimator/ to esojax/pretrained/universal2/ (smooth 0.75, as esojax fit
# records) and calibrate it: esojax experiment experiment=calibration 'experiment.families=[universal2]'

#!/bin/bash
# universal2's recipe, stages 2-4 (README.md here), from the repository root, in order.
# Stages 0 and 1 ran before the current record format: stage 1's product is read from git.
# FIT: the directory of stage 1's `esojax fit` (its data/ holds the seed-0 splits stage 2 trained
# on). Without it they are made again here: the validation split so made was checked to be the
# fit's (stage 1's estimator gives its recorded loss on it); the training split was not checked.
# fill_budget sizes the epochs to this machine's speed, so a rerun is close, not bit for bit;
# stage 4 from the shipped ctl-estimator/ and stage 2's product is bit for bit.
set -e
OUT=${OUT:-runs/universal2-recipe}
FIT=${FIT:-$OUT/fit}
mkdir -p "$OUT/stage1"
for f in estimator.json params.msgpack; do
  git show 87f7a27:esojax/pretrained/universal2/$f > "$OUT/stage1/$f"
done
if [ ! -d "$FIT/data" ]; then   # stage 1's splits: 148 136 training and 7 406 validation groups, seed 0
  esojax generate plant=universal2 split=train n=148136 seed=0 group=8 grid_share=0.5 out=$FIT/data progress=false
  esojax generate plant=universal2 split=validation n=7406 seed=0 group=8 grid_share=0.5 out=$FIT/data progress=false
fi

# Stage 2: 148 136 more groups (seed 1), half the off-grid Λ log-uniform in |λ| (1 654 s here),
# joined to stage 1's; 40 minutes from stage 1, validated on stage 1's validation split.
esojax generate plant=universal2 split=train n=148136 seed=1 group=8 grid_share=0.5 log_share=0.5 \
  out=$OUT/log-data progress=false
python -c "from esojax import data; data.concatenate(['$FIT/data', '$OUT/log-data'], '$OUT/slow-data')"
esojax train plant=universal2 model=lean data=$OUT/slow-data validation=$FIT/data init=$OUT/stage1 \
  out=$OUT/slow lr=3e-4 batch_size=32 epochs=10 max_seconds=2400 fill_budget=true rank_weight=2.0 \
  schedule=cosine loss=log_mse calibration_systems=0 progress=false

# Stage 3: 120 000 groups (seed 3), four fifths of the off-grid Λ log-uniform, diverged loops kept
# (2 048 s here), then those samples dropped: the control's 119 213 groups; 45 minutes from stage 2.
esojax generate plant=universal2 split=train n=120000 seed=3 group=8 grid_share=0.5 log_share=0.8 \
  keep_diverged=true out=$OUT/kd progress=false
python -m experiments.universal.universal2.drop_diverged $OUT/kd $OUT/ctl
esojax train plant=universal2 model=lean data=$OUT/ctl validation=$FIT/data init=$OUT/slow/estimator \
  out=$OUT/train-ctl lr=3e-4 batch_size=32 epochs=10 max_seconds=2700 fill_budget=true rank_weight=2.0 \
  schedule=cosine loss=log_mse calibration_systems=0 progress=false

# Stage 4: the mean of stage 2's and stage 3's weights (the shipped control is ctl-estimator/ here).
python -m experiments.universal.universal2.soup $OUT/soup $OUT/train-ctl/estimator $OUT/slow/estimator
python -m benchmarks.universal --universal2 $OUT/soup --out $OUT/zero_shot.json
# Then copy $OUT/soup/ to esojax/pretrained/universal2/ and calibrate it (README.md here).

#!/bin/bash
# Session 22's fine-tunes on universal2_wide without grid_log (README.md here). Not what ships.
# Run from the repository root; both fine-tunes side by side, one core each.
set -e
OUT=${OUT:-runs/universal2-wide-uniform}
TRUTH=${TRUTH:-runs/universal-truth}
HERE=experiments/universal/wide-uniform
export PYTHONPATH=.
P=benchmarks.plants.universal2_wide:AS_UNIVERSAL2
# 4 000 validation groups (81 s, 8 redrawn) and 120 000 training groups (1 651 s on both
# cores beside other work, 2 264 redrawn): session 18's data recipe, grid_log off.
esojax generate plant=$P split=validation n=4000 seed=0 group=8 grid_share=0.5 out=$OUT/val progress=false
esojax generate plant=$P split=train n=120000 seed=4 group=8 grid_share=0.5 log_share=0.8 out=$OUT/tr progress=false
# Session 18's fine-tune recipe from the shipped universal2, 35 minutes, training seeds 0 and 1.
for seed_core in "0 0" "1 1"; do
  set -- $seed_core
  taskset -c $2 esojax train plant=$P model=lean data=$OUT/tr validation=$OUT/val init=esojax/pretrained/universal2 \
    lr=3e-4 batch_size=32 epochs=10 max_seconds=2100 fill_budget=true rank_weight=2.0 schedule=cosine \
    loss=log_mse calibration_systems=0 progress=false seed=$1 out=$OUT/train_seed$1 &
done
wait
for s in 0 1; do
  python experiments/universal/censored/soup.py $OUT/soup_seed$s $OUT/train_seed$s/estimator shipped
done
python experiments/universal/broad/errors.py --truth $TRUTH --validation $OUT/val --estimators shipped
E="shipped wide=$OUT/train_seed0/estimator wide_soup=$OUT/soup_seed0 wide_seed1=$OUT/train_seed1/estimator \
  wide_soup_seed1=$OUT/soup_seed1"
ENS="shipped+wide shipped+wide_seed1"
python experiments/universal/broad/score.py --truth $TRUTH --out $OUT/seed7.json --estimators $E --ensembles $ENS \
  --families ns benchmarks.plants.friction_arm:FRICTION_ARM benchmarks.plants.ship_heading:SHIP_HEADING \
  tests.plants.pendulum:PENDULUM benchmarks.plants.quad_altitude:QUAD_ALTITUDE benchmarks.plants.hydraulic_axis:HYDRAULIC_AXIS
python experiments/universal/broad/score.py --truth $TRUTH --seed 23 --systems 200 --out $OUT/seed23.json \
  --estimators $E --ensembles $ENS --families ns benchmarks.plants.friction_arm:FRICTION_ARM \
  benchmarks.plants.ship_heading:SHIP_HEADING benchmarks.plants.hydraulic_axis:HYDRAULIC_AXIS \
  tests.plants.pendulum:PENDULUM benchmarks.plants.quad_altitude:QUAD_ALTITUDE
# results.json here: the two files' rows, rounded to 0.01, under seed_7 and seed_23.

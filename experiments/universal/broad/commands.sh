#!/bin/bash
# Session 21's broad experiment (README.md here): universal2 fine-tuned on a family with two more
# kinds of term (benchmarks/plants/universal2_broad.py), scored zero-shot on the benchmark's
# systems beside the shipped estimator. Not what ships. Run from the repository root.
set -e
OUT=${OUT:-runs/universal2-broad}
HERE=experiments/universal/broad
export PYTHONPATH=.
# Under universal2's name (AS_UNIVERSAL2): the fine-tune keeps universal2's criteria normaliser.
P=benchmarks.plants.universal2_broad:AS_UNIVERSAL2
python experiments/universal/edges/divergence.py --systems 1024 --families benchmarks.plants.universal2_broad:UNIVERSAL2_BROAD
# 4 000 validation groups (67 s) and 120 000 training groups (both cores, about 25 minutes).
esojax generate plant=$P split=validation n=4000 seed=0 group=8 grid_share=0.5 grid_log=true \
  out=$OUT/val progress=false
esojax generate plant=$P split=train n=120000 seed=4 group=8 grid_share=0.5 log_share=0.8 grid_log=true \
  out=$OUT/tr progress=false
# Session 18's fine-tune recipe from the shipped universal2, 35 minutes on one core.
taskset -c 0 esojax train plant=$P model=lean data=$OUT/tr validation=$OUT/val init=esojax/pretrained/universal2 \
  lr=3e-4 batch_size=32 epochs=10 max_seconds=2100 fill_budget=true rank_weight=2.0 schedule=cosine \
  loss=log_mse calibration_systems=0 progress=false out=$OUT/train
python experiments/universal/censored/soup.py $OUT/broad_soup $OUT/train/estimator shipped
# The same fine-tune at two lower peak learning rates, side by side, one core each.
for lr_core in "1e-4 0" "3e-5 1"; do
  set -- $lr_core
  taskset -c $2 esojax train plant=$P model=lean data=$OUT/tr validation=$OUT/val init=esojax/pretrained/universal2 \
    lr=$1 batch_size=32 epochs=10 max_seconds=2100 fill_budget=true rank_weight=2.0 schedule=cosine \
    loss=log_mse calibration_systems=0 progress=false out=$OUT/train_lr$1 &
done
wait
FAMILIES="ns benchmarks.plants.ship_heading:SHIP_HEADING tests.plants.pendulum:PENDULUM \
  benchmarks.plants.friction_arm:FRICTION_ARM benchmarks.plants.hydraulic_axis:HYDRAULIC_AXIS \
  benchmarks.plants.quad_altitude:QUAD_ALTITUDE"
# Every grid candidate's truth on the benchmark's systems once, then each estimator scored on it.
python $HERE/score.py --truth $OUT/truth --out $HERE/results.json --ensembles shipped+broad \
  --estimators shipped broad=$OUT/train/estimator broad_soup=$OUT/broad_soup \
  broad_lr1e-4=$OUT/train_lr1e-4/estimator broad_lr3e-5=$OUT/train_lr3e-5/estimator --families $FAMILIES
python $HERE/errors.py --truth $OUT/truth --validation $OUT/val --estimators shipped \
  broad=$OUT/train/estimator broad_lr3e-5=$OUT/train_lr3e-5/estimator \
  --families ns benchmarks.plants.friction_arm:FRICTION_ARM benchmarks.plants.ship_heading:SHIP_HEADING > $HERE/errors.txt

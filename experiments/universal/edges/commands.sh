#!/bin/bash
# Session 20's edges experiment (README.md here): the benchmark families with one term out, then
# universal2 fine-tuned on its widened variant with the grid's slow corner drawn more often.
# Not what ships. Run from the repository root.
set -e
OUT=${OUT:-runs/universal2-wide}
HERE=experiments/universal/edges
export PYTHONPATH=.:$HERE
python benchmarks/universal.py --families variants:NS_Q0 variants:NS_Q05 --out $HERE/ns_quadratic.json
python benchmarks/universal.py --families variants:NS_G0 --out $HERE/ns_gain.json
python benchmarks/universal.py --families variants:FA_G0 variants:FA_C0 --out $HERE/friction_arm_terms.json
python $HERE/divergence.py
P=benchmarks.plants.universal2_wide:UNIVERSAL2_WIDE
# 4 000 validation groups (62.5 s, 116 redrawn) and 120 000 training groups (1 220 s, 4 126 redrawn).
esojax generate plant=$P split=validation n=4000 seed=0 group=8 grid_share=0.5 grid_log=true \
  out=$OUT/val progress=false
esojax generate plant=$P split=train n=120000 seed=4 group=8 grid_share=0.5 log_share=0.8 grid_log=true \
  out=$OUT/tr progress=false
# Session 18's fine-tune recipe from the shipped universal2, 35 minutes on one core.
taskset -c 0 esojax train plant=$P model=lean data=$OUT/tr validation=$OUT/val init=esojax/pretrained/universal2 \
  lr=3e-4 batch_size=32 epochs=10 max_seconds=2100 fill_budget=true rank_weight=2.0 schedule=cosine \
  loss=log_mse calibration_systems=0 progress=false out=$OUT/train
python experiments/universal/censored/soup.py $OUT/wide $OUT/train/estimator
python experiments/universal/censored/soup.py $OUT/wide_soup $OUT/train/estimator shipped
python benchmarks/universal.py --universal2 $OUT/wide --out $OUT/wide.json \
  --families ns benchmarks.plants.friction_arm:FRICTION_ARM tests.plants.pendulum:PENDULUM \
  benchmarks.plants.levitation:LEVITATION m1d benchmarks.plants.ship_heading:SHIP_HEADING \
  benchmarks.plants.quad_altitude:QUAD_ALTITUDE
python $HERE/corner.py --families ns benchmarks.plants.friction_arm:FRICTION_ARM tests.plants.pendulum:PENDULUM

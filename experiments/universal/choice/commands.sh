#!/bin/bash
# Session 22's choice-rule experiment (README.md here). Not what ships. Run from the repository
# root; TRUTH keeps each family's study (../broad/score.py's kept_truth: minutes per family).
set -e
TRUTH=${TRUTH:-runs/universal-truth}
HERE=experiments/universal/choice
export PYTHONPATH=.
FAMILIES="ns benchmarks.plants.friction_arm:FRICTION_ARM benchmarks.plants.ship_heading:SHIP_HEADING \
  tests.plants.pendulum:PENDULUM benchmarks.plants.quad_altitude:QUAD_ALTITUDE \
  benchmarks.plants.hydraulic_axis:HYDRAULIC_AXIS"
# The benchmark's draw (seed 7, 100 systems), with session 21's broad fine-tunes as ensemble
# members (../broad/commands.sh writes them; leave --estimators out without them).
python $HERE/rules.py --truth $TRUTH --families $FAMILIES \
  --estimators lr3e-4=runs/universal2-broad/train/estimator lr1e-4=runs/universal2-broad/train_lr1e-4/estimator \
  lr3e-5=runs/universal2-broad/train_lr3e-5/estimator > $HERE/rules_seed7.txt
# A fresh draw: seed 23, 200 systems, the three families that miss.
python $HERE/rules.py --truth $TRUTH --seed 23 --systems 200 --families ns \
  benchmarks.plants.friction_arm:FRICTION_ARM benchmarks.plants.ship_heading:SHIP_HEADING > $HERE/rules_seed23.txt
# Session 23: the shipped estimator's predicted / true criteria at the slowest corner and elsewhere.
python $HERE/corner_bias.py --truth $TRUTH --families ns benchmarks.plants.friction_arm:FRICTION_ARM \
  benchmarks.plants.ship_heading:SHIP_HEADING > $HERE/corner_bias.txt

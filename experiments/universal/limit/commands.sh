#!/bin/bash
# Session 24's measurements of universal2 at the grid's slow corner (README.md here). Nothing ships.
# Run from the repository root. TRUTH: score.py's truth directory (ns, friction_arm, ship_heading at
# the benchmark's seed 7); VAL and the two estimators: ../grid-log/commands.sh's outputs.
set -e
TRUTH=${TRUTH:-runs/universal-truth}
GRID_LOG=${GRID_LOG:-runs/universal2-grid-log}
OUT=${OUT:-runs/universal2-limit}
HERE=experiments/universal/limit
export PYTHONPATH=.
FAMILIES="ns benchmarks.plants.friction_arm:FRICTION_ARM benchmarks.plants.ship_heading:SHIP_HEADING"
python $HERE/in_family.py > $HERE/in_family.txt
python $HERE/corner_error.py --data $GRID_LOG/val --estimators shipped grid_log=$GRID_LOG/train_seed0/estimator \
  grid_log_seed1=$GRID_LOG/train_seed1/estimator | sed "s#$GRID_LOG/val#VAL#" > $HERE/corner_error.txt
# The twin: about 8 minutes for the three families on one core.
python $HERE/twin.py --truth $TRUTH --out $OUT/twin --families $FAMILIES
python $HERE/score_twin.py --truth $TRUTH --twin $OUT/twin --families $FAMILIES --out $HERE/twin_scores.json

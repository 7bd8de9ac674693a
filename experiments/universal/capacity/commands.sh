#!/bin/bash
# Does a larger model than lean pay on universal2? (README.md here; session 19.) From random
# weights, on session 18's control split (119 213 groups of 8, experiments/universal/censored/
# commands.sh makes it) validated on the 55-minute fit's validation split, one core each.
set -e
OUT=${OUT:-runs/universal2-censored}
common="plant=universal2 data=$OUT/ctl validation=$OUT/val lr=1e-3 batch_size=32 rank_weight=2.0 \
 schedule=cosine loss=log_mse calibration_systems=0 progress=false"
# Equal epochs: the same 6-epoch cosine schedule for both, started together.
taskset -c 1 esojax train $common model=paper epochs=6 out=runs/capacity/paper &
taskset -c 0 esojax train $common model=lean epochs=6 out=runs/capacity/lean
# Equal time, on the core lean's run leaves free: lean for about as long as the paper model's
# 6 epochs take, its epochs sized to that.
taskset -c 0 esojax train $common model=lean epochs=24 max_seconds=3000 fill_budget=true out=runs/capacity/lean-time
wait

# What intervals and familiarity need (docs/method.md §8), measured for each shipped estimator on
# fresh systems of its family and written beside its weights (which stay as they are).
name: calibration
families: [m1d, ns, motor_speed, universal1, universal2]
systems: 200          # calibration systems: each runs every grid candidate (1 540 at order 2, 210 at order 1)
# More for a family whose narrow intervals (M1D's, 5 % of J) move most with the draw of 200:
# their coverage spread ±3 % over draws; 400 covered 88.0 % of 1 400 test systems, 1 000 brings
# the draw's spread to ±1 %; universal1's covered 85.9 % with 200 and universal2's 85.8 %
# (experiments/calibration/README.md).
systems_of: {m1d: 1000, universal1: 1000, universal2: 1000}
novelty_systems: 6000 # basic experiments that fit the familiarity score (the reference a score finds the nearest of), and as many that set its threshold
seed: 50000
familiarity_only: false  # true: measure only the familiarity score again, keep the intervals' arrays
pretrained_dir: null  # where the estimators are; null: esojax/pretrained (what esojax.load_estimator reads)

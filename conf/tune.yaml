# esojax tune: observer eigenvalues from one recorded basic experiment (the design's ω0, docs/method.md §1.8).
defaults:
  - cli_defaults
  - plant: m1d
  - _self_

# `experiment=FILE` on the command line: a CSV or NPZ recording of ẑ (the design's samples, one
# column per observer state: order + 1), see esojax.recording. (Stored as `recording`: `experiment` names a config group too.)
recording: ???       # FILE: a CSV or NPZ of the basic experiment's ẑ (docs/method.md §5.1)
sigma_n: null       # null: taken from the file's metadata
x_test0: null       # the basic experiment's initial state, one value per plant state (x1 or [x1, x2]); null: from the file
x0: null            # the final experiment's initial state, one value per plant state (x1 or [x1, x2]); null: from the file
# The choice rule (esojax.ChoiceRule, docs/method.md §4.4): weights, constraints, smooth, refine.
weights: {IAE: 1.0, IAC: 0.0, IACD: 0.0, IADEE: 0.0}  # α of J = Σ α·criterion
constraints: {IAE: null, IAC: null, IACD: null, IADEE: null}  # e.g. constraints.IAC=5: predicted IAC <= 5
smooth: null         # > 0: arg-min of the predicted log J blurred by a Gaussian of this many grid steps; 0: the plain arg-min; null: the estimator's own (esojax fit's: 0.75, the shipped ones: 0)
refine: false        # polish the best grid point by gradient descent through the estimator
level: 0.9           # coverage of the printed intervals of the criteria and J at the choice (docs/method.md §8.1)
# plant=universal: a loop without a model, in its own units (docs/method.md §7), tuned by the
# shipped universal estimator of its order; the recording is the basic experiment at that k:
# every eigenvalue at -6.25 k, 40/k long, 1000 samples of ẑ (25 k per time unit).
order: null          # plant=universal: the plant's order, 1 or 2
g_hat: null          # plant=universal: the loop's nominal input gain ĝ (b0), non-zero
k: null              # plant=universal: the loop's controller gain (closed-loop poles at -k), > 0
x_scale: 1.0         # plant=universal: the size of the states the loop works at, > 0
estimator: null     # an estimator directory; null: the pretrained one shipped for the plant
checkpoint: null    # the older name of estimator=
out: auto           # FILE: λ, gains, predicted criteria, J and intervals as JSON; auto: tune_result.json here, numbered (tune_result_2.json, ...) so as not to replace an earlier run's; null: none
plot: auto          # FILE (.png, .pdf, .svg, ...): predicted J over λ; auto: tune_landscape.png here, numbered as out; null: no figure
export: null        # DIR: write the tuned observer and controller for a rig, DIR/observer.json and DIR/observer.h (C99; docs/method.md §5.4)
export_dt: null     # the rig's sample period for export=DIR, > 0; null: the design's (for plant=universal: 0.004/k, in the loop's time unit)

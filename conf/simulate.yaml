# esojax simulate: one closed loop, its four criteria and a plot of x1, u and d vs d̂ (record=FILE: the basic experiment as a recording for esojax tune experiment=FILE).
defaults:
  - cli_defaults
  - plant: m1d
  - case: ${plant}_reference
  - _self_

lambdas: null       # the observer's eigenvalues [λ1, λ2, λ3] (order 1: [λ1, λ2]), all < 0; null: every one at -basic_omega0 (-25 for the paper's design)
seed: 0             # the noise stream (the case's sigma_n sets its size)
k: null             # controller gain; null: the plant family's design (4 for the paper's); plant=universal: the loop's, required
plot: auto          # FILE (.png, .pdf, .svg, ...): x1, u and d vs d̂ over t; auto: simulate.png here, numbered (simulate_2.png, ...) so as not to replace an earlier run's; null: no figure
record: null        # FILE (.csv or .npz): write the basic experiment (the case from x_test0 under the design's basic observer) as a recording esojax tune experiment=FILE reads
record_rate: null   # rate of the recording's rows: null, the design's record rate; or a whole multiple of it (1000: a rig-like 1 kHz log of the paper's design; plant=universal: of 25 k)
# plant=universal order= g_hat= k= x_scale=: a loop without a model in its own units (docs/method.md §7.1),
# simulated as the reference system of universal{order} (its parameters' midpoints, canonical units) mapped
# exactly to them: lambdas, x_test0, x0 (default 0.5 x_scale in x1), sigma_n, record_rate and every output
# are the loop's (ẑ at 25 k per time unit, the basic experiment at -6.25 k), what esojax tune plant=universal reads.
order: null         # plant=universal: the plant's order, 1 or 2; with g_hat and k, universal{order}'s reference system in the loop's units: lambdas, x_test0, x0 (null: 0.5 x_scale in x1), sigma_n, record_rate and every output are the loop's
g_hat: null         # plant=universal: the loop's nominal input gain ĝ (b0), non-zero
x_scale: 1.0        # plant=universal: the size of the states the loop works at, > 0

# esojax simulate: one closed loop, its four criteria and a plot of x1, u and d vs d̂ (record=FILE: the basic experiment as a recording for esojax tune).
defaults:
  - cli_defaults
  - plant: m1d
  - case: ${plant}_reference
  - _self_

lambdas: null       # the observer's eigenvalues [λ1, λ2, λ3] (order 1: [λ1, λ2]), all < 0; null: every one at -basic_omega0 (-25 for the paper's design)
seed: 0             # the noise stream (the case's sigma_n sets its size)
k: null             # controller gain; null: the plant family's design (4 for the paper's)
plot: simulate.png  # null: no figure
record: null        # FILE (.csv or .npz): write the basic experiment (the case from x_test0 under the design's basic observer) as a recording esojax tune experiment=FILE reads
record_rate: null   # Hz of the recording's rows: null, the design's record rate; or a whole multiple of it (1000: a rig-like 1 kHz log of the paper's design)

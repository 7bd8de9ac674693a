# Paper Fig. 2: the four criteria of the M1D case of docs/method.md §4.4 against the bandwidth ω0 ∈ [1, 80].
name: criteria_vs_bandwidth
plant: m1d
params: {b1: -8.8255, b2: -20.169, b3: 0.25, b4: 0.25, b5: 2.0, b6: 1.0, b7: 1.0}
sigma_n: 0.0059
x0: [1.0, 0.0]
omega0: {start: 1.0, stop: 80.0, num: 80}
seeds: 20   # noise realisations averaged per ω0 (the paper shows one)

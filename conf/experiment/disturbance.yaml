# Paper Fig. 1: the external disturbance d*(t) of M1D for b3 = b4 = 0.25, b5 = 2, b6 = 1, b7 = 1
# and K_I/(JR) = 20.169 (b2 = -20.169).
name: disturbance
plant: m1d
params: {b1: -8.8255, b2: -20.169, b3: 0.25, b4: 0.25, b5: 2.0, b6: 1.0, b7: 1.0}

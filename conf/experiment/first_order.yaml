# First-order ADRC (docs/method.md §1) on the shipped motor_speed family: 100 random systems per
# weighting tuned from one basic experiment each, against a random ω0 over the design's range
# (U[5, 200]) and the ideal; and one landscape over λ1 × λ2 with the NN, ideal and best-bandwidth choices.
name: first_order
systems: 100
setups:
  - {plant: motor_speed, weights: {IAE: 1.0}, label: "motor speed, J = IAE"}
  - {plant: motor_speed, weights: {IAE: 1.0, IAC: 1.0}, label: "motor speed, J = IAE + IAC"}
  - {plant: motor_speed, weights: {IAE: 0.9, IAC: 0.0998, IACD: 0.0002}, label: "motor speed, J = 0.9 IAE + 0.0998 IAC + 0.0002 IACD"}
  - {plant: motor_speed, weights: {IADEE: 1.0}, label: "motor speed, J = IADEE"}
  - {plant: motor_speed, weights: {IAE: 1.0, IAC: 1.0, IACD: 0.01}, label: "motor speed, J = IAE + IAC + 0.01 IACD (control jitter priced)"}
landscape:
  label: "reference speed loop (docs/method.md §2.4)"
  plant: motor_speed
  weights: {IAE: 1.0, IAC: 1.0, IACD: 0.01}  # with IAE + IAC alone the fastest observer wins here
  params: [2.0, 8.0, 80.0, 5.0, 25.0, 2.0, 8.0, 2.0]
  sigma_n: 0.1
  x_test0: [3.0]
  x0: [4.0]
checkpoints: {motor_speed: null}   # null: the shipped estimator
seed: 0

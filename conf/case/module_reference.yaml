# @package _global_
# The reference case of a plant family given as plant=module:attribute: parameters left out
# are the midpoints of their sampling ranges, x0 / x_test0 left null are half the top of the
# family's x0 range in x1 and 0 elsewhere (esojax.commands.reference_inputs).
params: {}
sigma_n: 0.0
x_test0: null
x0: null

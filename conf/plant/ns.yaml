# The nonlinear benchmark system of SPEC §2 (g_hat = +1, see SPEC).
name: ns

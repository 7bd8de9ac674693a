# The nonlinear benchmark system of docs/method.md §2.1 (g_hat = +1, see there).
name: ns

# A loop without a model (esojax tune plant=universal order= g_hat= k= x_scale=): docs/method.md §7.3.
name: universal

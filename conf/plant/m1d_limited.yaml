# The M1D servo on an amplifier that saturates at ±1.5 (docs/method.md §2.5; the limit lives in esojax/plants/m1d_limited.py).
name: m1d_limited

# The DC-motor 1-DoF manipulator of docs/method.md §2.2 (ranges and g_hat live in esojax/plants/m1d.py).
name: m1d

# The first-order DC-motor speed loop of docs/method.md §2.4 (ranges, design and g_hat live in esojax/plants/motor_speed.py).
name: motor_speed

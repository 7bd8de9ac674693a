# The universal order-1 family in canonical units of docs/method.md §7.2 (ranges live in esojax/plants/universal.py).
name: universal1

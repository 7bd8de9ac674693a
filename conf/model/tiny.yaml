# A toy size for tests and smoke runs (works with shortened horizons).
name: tiny

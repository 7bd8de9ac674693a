# A user-defined plant, as a user would add one: this file plus benchmarks/plants/pendulum.py.
# Use it with `esojax <command> plant=pendulum hydra.searchpath=[file://tests/conf]`.
name: benchmarks.plants.pendulum:PENDULUM

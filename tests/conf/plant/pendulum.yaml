# A user-defined plant, as a user would add one: this file plus tests/plants/pendulum.py.
# Use it with `esojax <command> plant=pendulum hydra.searchpath=[file://tests/conf]`.
name: tests.plants.pendulum:PENDULUM

# Fixed eigenvalues for a loop that runs no experiment (docs/method.md §7.4): every canonical grid
# candidate on fresh systems of each universal family; writes the table esojax.defaults ships.
name: default_lambdas
systems_order1: 300
systems_order2: 100
seed: 11
table_dir: null   # where the tables go; null: esojax/pretrained/defaults (what esojax.default_lambdas reads)

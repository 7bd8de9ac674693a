# esojax generate: a dataset split of simulated closed loops (docs/method.md §2.3, §3.1, §5.2).
defaults:
  - cli_defaults
  - plant: m1d
  - _self_

split: train        # train | validation | test | all (all: the three paper-size splits)
n: null             # samples; null: the paper's size for the split (80 000 / 20 000 / 12 000)
seed: 0             # the dataset's stream: sample i depends on (seed, split, i) only
out: ???            # dataset directory (one sub-directory per split)
shard_size: 4096    # samples per atomically written shard (the unit of resumption)
chunk_size: 16384   # loops per compiled simulation call
shard_range: null   # [first, stop): only these shards (one job of a sweep)
progress: true      # on a terminal only, a bar on stderr: "generate train" (the summary line prints either way)
group: 1           # final experiments (Λ) per basic experiment; > 1: for ranking-aware training
grid_share: 0.0    # share of the final Λ drawn from the tuning grid's distinct candidates (esojax fit: 0.5)
log_share: 0.0     # share of the other final Λ drawn log-uniform in |λ| (slow observers more often; docs/method.md §3.1)
grid_log: false    # weight the grid draw's candidates log-uniformly in |λ| (the slow corner 26x as often; §3.1)
keep_diverged: false  # keep a sample whose final loop diverged, its criteria inf (the estimator learns which Λ fail; §3.1)
n_steps: null       # horizon in steps of dt; null: the family's design (10 000 for the paper's; shorter only for quick tests)

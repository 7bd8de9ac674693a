# esojax experiment NAME: reproduce one of the paper's tables or figures under experiments/NAME/.
defaults:
  - cli_defaults
  - experiment: criteria_vs_bandwidth
  - _self_

out_root: experiments  # each experiment writes under out_root/NAME/
overwrite: false       # true: replace a folder of committed results (one holding a README.md), as when rerunning experiments/NAME/ in this repository

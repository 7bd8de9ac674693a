# esojax experiment NAME: reproduce one of the paper's tables or figures under experiments/NAME/.
defaults:
  - cli_defaults
  - experiment: criteria_vs_bandwidth
  - _self_

out_root: experiments  # each experiment writes under out_root/NAME/

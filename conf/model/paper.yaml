# The paper's architecture (docs/method.md §3.2; the paper's appendix): conv 8..1024 filters,
# Dense 512 embedding.
name: paper

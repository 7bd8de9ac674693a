# The paper's architecture (SPEC §3, appendix): conv 8..1024 filters, Dense 512 embedding.
name: paper

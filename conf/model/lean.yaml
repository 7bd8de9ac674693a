# The paper's structure with convolutions capped at 128 filters and a 256-wide embedding.
name: lean

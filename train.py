"""Train PPN or PPO2: `python train.py [--config configs/FILE.yaml] [--FIELD VALUE ...]` (see --help)."""

from ppn_jax.cli import exit_with, main

if __name__ == "__main__":
    exit_with(main())

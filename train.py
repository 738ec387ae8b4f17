"""Train PPN or PPO2: `python train.py [--config configs/FILE.yaml] [--FIELD VALUE ...]` (see --help)."""

from ppn_jax.cli import entry

if __name__ == "__main__":
    entry()

"""Train PPN or PPO2: `python train.py [--config configs/FILE.yaml] [--FIELD VALUE ...]` (see --help)."""

import sys

from ppn_jax.cli import main

if __name__ == "__main__":
    sys.exit(main())

"""`python -m ppn_jax [--FIELD VALUE ...]` trains, as `ppn-train` and `python train.py` do."""

from ppn_jax.cli import entry

entry()

"""Test configuration.

64-bit mode is on for the whole suite, so float64 tests mean float64; tests of
float32 behaviour ask for it explicitly. Statistical tests use fixed seeds and
state their false-alarm rate in their docstrings.
"""

import os

os.environ.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

"""Fixtures of the differentiable renderer's tests: float64 JAX for one test at a
time (``jax_enable_x64`` is restored afterwards, so it never leaks)."""

import jax
import pytest


@pytest.fixture
def x64():
    """JAX with float64 as its default float type, for this test only."""
    before = jax.config.jax_enable_x64
    jax.config.update("jax_enable_x64", True)
    try:
        yield
    finally:
        jax.config.update("jax_enable_x64", before)

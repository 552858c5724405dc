import numpy as np
import pytest

from engine.cases import param_vector, resolve_params, resolve_settings, settings_vector


@pytest.fixture
def vectors():
    """Build (p, s) vectors from keyword dicts, validated like simulate() does."""

    def build(params=None, settings=None):
        return (
            param_vector(resolve_params(params or {})),
            settings_vector(resolve_settings(settings or {})),
        )

    return build


def rel(a, b):
    return abs(a - b) / max(abs(b), 1e-300)


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@pytest.fixture(autouse=True)
def _close_figures():
    """Figures a test drew are closed after it, so a module of plot tests never holds dozens."""
    yield
    import sys

    if "matplotlib.pyplot" in sys.modules:
        sys.modules["matplotlib.pyplot"].close("all")

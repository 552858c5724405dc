"""The README documents what the code has: every parameter, setting, threshold and column."""
import pathlib

import pytest

from engine.integrator.settings import SETTING_NAMES
from engine.io.parquet import LABELS
from engine.metrics.classify import DERIVED, THRESHOLDS
from engine.metrics.online import METRIC_NAMES
from engine.model.params import NAMES

README = (pathlib.Path(__file__).parents[1] / "README.md").read_text()


@pytest.mark.parametrize("name", [*NAMES, *SETTING_NAMES, *THRESHOLDS, *(d[0] for d in DERIVED), *LABELS])
def test_readme_documents(name):
    assert f"`{name}`" in README


@pytest.mark.parametrize("name", [m for m in METRIC_NAMES if m not in ("n_accepted", "n_rejected", "n_rhs")])
def test_readme_documents_every_metric_column(name):
    assert f"`{name}`" in README


def test_readme_shows_the_two_commands():
    assert "make sweep CONFIG=friction.toml" in README and "make test" in README

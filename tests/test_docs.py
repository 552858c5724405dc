"""The README documents what the code has: every parameter, setting, threshold and column."""
import pathlib

import pytest

from engine.integrator.settings import SETTING_NAMES
from engine.io.parquet import BOOKKEEPING_METRICS, LABELS
from engine.metrics.classify import DERIVED, THRESHOLDS
from engine.metrics.online import METRIC_NAMES
from engine.metrics.predict import PREDICTED_NAMES
from engine.model.params import NAMES

ROOT = pathlib.Path(__file__).parents[1]
README = (ROOT / "README.md").read_text()


@pytest.mark.parametrize("name", [*NAMES, *SETTING_NAMES, *THRESHOLDS, *(d[0] for d in DERIVED), *LABELS,
                                  *PREDICTED_NAMES])
def test_readme_documents(name):
    assert f"`{name}`" in README


@pytest.mark.parametrize("name", [BOOKKEEPING_METRICS.get(m, m) for m in METRIC_NAMES])
def test_readme_documents_every_metric_column(name):
    assert f"`{name}`" in README


def test_readme_shows_the_two_commands():
    assert "make sweep CONFIG=friction.toml" in README and "make test" in README


def _blocks(language):
    import re

    return re.findall(r"```" + language + r"\n(.*?)```", README, flags=re.S)


def test_the_readme_config_example_is_valid(tmp_path):
    from engine.io.config import load_config
    from engine.sweep.grid import Plan

    sweep = next(b for b in _blocks("toml") if "[[grid]]" in b and "name =" in b)
    path = tmp_path / "readme.toml"
    path.write_text(sweep.replace('description = "..."', 'description = "from the README"'))
    plan = Plan(load_config(path))
    assert plan.n_cases == 17 * 3 * 16
    plan.digests()  # every case checks out


def test_the_readme_python_example_runs():
    code = next(b for b in _blocks("python") if "engine.simulate" in b)
    namespace = {}
    exec(code, namespace)
    assert namespace["row"]["regime"] == "impacting"  # the second call's case: mu 0.01 at 2.29 Hz
    # The values its comments quote are the ones the calls return.
    import engine

    first = engine.simulate(mu=0.2, gap_mm=0.9, speed_hz=2.29, t_end_s=6.0, K_c=1e9)
    quoted = (first["regime"], round(first["whirl_ratio"], 1), first["valid"], first["in_model_range"])
    assert f"# {quoted!r}" in code.replace("(\'", "('"), quoted
    assert f"whirling at {abs(first['whirl_freq_hz']):.0f} Hz" in code
    paper = engine.simulate(mu=0.2, gap_mm=0.9, speed_hz=2.29, t_end_s=6.0)
    assert paper["invalid_reason"] == "penetration" and f"sinks {paper['pen_ratio']:.2f} gaps" in code


def test_the_readme_parameter_reference_is_the_generated_one():
    # Every rotor field and every registered contact law's fields, with their defaults, units,
    # bounds and docs, as engine.reference writes them from the field lists.
    from engine.reference import parameter_tables

    assert parameter_tables() in README, "run python -m engine.reference and paste its output into the README"


def test_the_readmes_flagship_figures_are_the_generated_ones():
    """The README quotes docs/flagship.md (written by python -m engine.analysis from the maps), word
    for word, so a rerun that changes the numbers changes both or fails here."""
    flagship = (pathlib.Path(__file__).parents[1] / "docs" / "flagship.md").read_text()
    quoted = [line for line in flagship.splitlines()
              if line.startswith(("Valid physics:", "Inside the planar model's frequency range"))]
    assert len(quoted) == 2
    for line in quoted:
        assert f"> {line}" in README, line


def test_the_data_dictionary_is_the_generated_one():
    from engine.io.parquet import data_dictionary

    text = (ROOT / "docs" / "columns.md").read_text()
    assert text == data_dictionary(), "run python -m engine.reference --columns > docs/columns.md"
    assert "docs/columns.md" in README


def test_every_column_of_a_part_carries_its_unit_and_meaning(tmp_path):
    """In the Parquet file itself, for a reader without the README: a map's every column."""
    import pyarrow.parquet as pq

    from engine.io.config import load_config
    from engine.sweep.run import run_sweep

    run_sweep(load_config(ROOT / "sweeps" / "smoke.toml"), out=tmp_path / "smoke", workers=1, progress=False)
    schema = pq.read_schema(sorted((tmp_path / "smoke").glob("part-*.parquet"))[0])
    bare = [f.name for f in schema if not (f.metadata or {}).get(b"description")]
    assert not bare
    assert schema.field("gap_m").metadata[b"unit"] == b"m" and schema.field("win_fn_mean_n").metadata[b"unit"] == b"N"
    assert b"backward_rolling" in schema.field("regime").metadata[b"description"]
    # Flags as pandas' nullable booleans (run-ups reach their target or not; constant speed has none),
    # and the regime an ordered categorical in the order of its labels.
    import pandas as pd

    from engine.metrics.classify import REGIMES

    df = pd.read_parquet(tmp_path / "smoke")
    assert str(df["target_reached"].dtype) == "boolean" and str(df["settled"].dtype) == "boolean"
    runup = df["grid"] != "constant_speed"
    assert df.loc[~runup, "target_reached"].isna().all() and df.loc[runup, "target_reached"].notna().all()
    assert df["regime"].cat.ordered and list(df["regime"].cat.categories) == list(REGIMES)

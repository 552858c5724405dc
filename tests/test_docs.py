"""The README and docs/ document what the code has: every parameter, setting, threshold and column,
in pages generated from the lists the code uses, with examples that run and links that resolve."""
import pathlib
import re

import pytest

from engine.integrator.settings import SETTING_NAMES
from engine.io.parquet import BOOKKEEPING_METRICS, LABELS
from engine.metrics.classify import DERIVED, THRESHOLDS
from engine.metrics.online import METRIC_NAMES
from engine.metrics.predict import PREDICTED_NAMES
from engine.model.params import NAMES

ROOT = pathlib.Path(__file__).parents[1]
README = (ROOT / "README.md").read_text()
PAGES = {path.name: path.read_text() for path in sorted((ROOT / "docs").glob("*.md"))}


@pytest.mark.parametrize("name", [*NAMES, *SETTING_NAMES, *THRESHOLDS])
def test_the_parameter_page_documents(name):
    assert f"| `{name}` |" in PAGES["parameters.md"]


@pytest.mark.parametrize("name", [*(d[0] for d in DERIVED), *LABELS, *PREDICTED_NAMES,
                                  *(BOOKKEEPING_METRICS.get(m, m) for m in METRIC_NAMES)])
def test_the_column_page_documents(name):
    assert f"| `{name}` |" in PAGES["columns.md"]


def test_the_generated_pages_are_what_the_code_writes():
    """docs/parameters.md and docs/columns.md: every rotor, stator and contact-law field, run setting,
    threshold and column, with its default, unit, bounds and meaning, as engine.reference writes them."""
    from engine.reference import pages

    for name, text in pages().items():
        assert PAGES[name] == text, f"run make docs (python -m engine.reference --write docs): {name}"


def test_the_readme_is_a_short_path():
    """About 200 lines; the references live in docs/, and the README links each of them."""
    assert len(README.splitlines()) <= 220
    for name in PAGES:
        assert f"(docs/{name})" in README, name


def _anchors(text):
    """GitHub's heading anchors: lower case, punctuation dropped, spaces to hyphens."""
    heads = re.findall(r"^#+ (.*)$", re.sub(r"```.*?```", "", text, flags=re.S), flags=re.M)
    return {re.sub(r"[^\w\- ]", "", h.lower().replace("`", "")).replace(" ", "-") for h in heads}


@pytest.mark.parametrize("page", ["README.md", *(f"docs/{name}" for name in PAGES)])
def test_every_link_resolves(page):
    path = ROOT / page
    text = re.sub(r"```.*?```", "", path.read_text(), flags=re.S)
    for target in re.findall(r"\]\(([^)\s]+)\)", text):
        if target.startswith(("http://", "https://")):
            continue
        file, _, anchor = target.partition("#")
        linked = (path.parent / file).resolve() if file else path
        assert linked.exists(), f"{page}: {target}"
        if anchor:
            assert anchor in _anchors(linked.read_text()), f"{page}: {target}"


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
    assert f"# {plan.n_cases} cases" in README  # the count the README's command line quotes


def test_the_readme_python_example_runs():
    code = next(b for b in _blocks("python") if "engine.simulate" in b)
    namespace = {}
    exec(code, namespace)
    assert namespace["row"]["regime"] == "impacting"  # the later call's case: mu 0.01 at 2.29 Hz
    # The values its comments quote are the ones the calls return.
    dry = namespace["dry"]
    quoted = (dry["regime"], round(dry["whirl_freq_hz"], 1), dry["valid"], dry["in_model_range"],
              dry["within_rig_limits"])
    assert f"# {quoted!r}: the rig's dry whip, measured at 23 Hz" in code, quoted
    assert abs(dry["whirl_freq_hz"] + 23.0) <= 2.0 and dry["regime"] == "backward_slipping"  # "the rig's dry whip"
    assert f"# {round(dry['drive_torque_ratio'], 1)}: the torque it took" in code
    rigid = namespace["rigid"]
    quoted = (rigid["regime"], round(rigid["whirl_ratio"], 1), rigid["valid"], rigid["in_model_range"])
    assert f"# {quoted!r}" in code, quoted
    assert f"whirling at {abs(rigid['whirl_freq_hz']):.0f} Hz, beyond the shaft's {rigid['model_max_hz']:.1f} Hz" in code
    import engine

    paper = engine.simulate(mu=0.2, gap_mm=0.9, speed_hz=2.29, t_end_s=6.0)
    assert paper["invalid_reason"] == "penetration" and f"sinks {paper['pen_ratio']:.2f} gaps" in code


def test_the_readmes_flagship_figures_are_the_generated_ones():
    """The README quotes docs/flagship.md (written by python -m engine.analysis from the maps), word
    for word, so a rerun that changes the numbers changes both or fails here."""
    flagship = (pathlib.Path(__file__).parents[1] / "docs" / "flagship.md").read_text()
    quoted = [line for line in flagship.splitlines()
              if line.startswith(("Valid physics:", "Inside the planar model's frequency range",
                                  "Against `rigid_ring`"))]
    assert len(quoted) == 3
    for line in quoted:
        assert f"> {line}" in README, line
    # "On a rigid ring the rotor rolls backward instead, almost always beyond the model's range": the
    # flagship has no rolling, the rigid ring's rolling lies beyond the range in nearly every cell.
    assert "no cell rolls backward" in quoted[1]
    rolling, beyond = map(int, re.search(r"(\d+) roll backward, (\d+) of them beyond", quoted[2]).groups())
    assert "rolls backward instead, almost always beyond the model's range" in README and beyond >= 0.95 * rolling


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
    assert str(df["within_rig_limits"].dtype) == "boolean" and df["within_rig_limits"].notna().all()  # steel: judged
    assert set(df["rig_limit"].cat.categories) >= {"none", "shaft_torsion", "not_judged"}
    runup = df["grid"] != "constant_speed"
    assert df.loc[~runup, "target_reached"].isna().all() and df.loc[runup, "target_reached"].notna().all()
    assert df["regime"].cat.ordered and list(df["regime"].cat.categories) == list(REGIMES)


def test_the_first_run_note_the_docs_quote_is_the_one_a_sweep_prints():
    source = (ROOT / "engine" / "sweep" / "run.py").read_text()
    for page in (README, PAGES["running.md"], PAGES["performance.md"]):
        quoted = re.search(r'"(compiling kernels \(the first\s+run on this machine only) \.\.\.\)"', page).group(1)
        assert " ".join(quoted.split()) in source

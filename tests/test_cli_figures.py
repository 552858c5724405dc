"""The run and plot commands, and the plot functions, on real output."""
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from engine import plots
from engine.io.config import load_config
from engine.sweep.run import run_sweep


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    out = tmp_path_factory.mktemp("smoke") / "smoke"
    run_sweep(load_config("sweeps/smoke.toml"), out=out, workers=2, progress=False)
    return out


def test_plot_command_writes_the_standard_set(smoke):
    proc = subprocess.run([sys.executable, "-m", "engine", "plot", str(smoke)], capture_output=True, text=True, check=True)
    written = proc.stdout.split()
    assert any(p.endswith("constant_speed_regimes.png") for p in written)
    assert any(p.endswith("runup_curves.png") for p in written)
    assert all((smoke / "_figures").joinpath(p.split("/")[-1]).stat().st_size > 5000 for p in written)
    assert len(pd.read_parquet(smoke)) == 13  # figures do not break reading the map back


def test_plot_command_one_map_and_bad_column(smoke):
    ok = subprocess.run([sys.executable, "-m", "engine", "plot", str(smoke), "--grid", "constant_speed", "--x", "mu",
                         "--y", "speed_hz", "--facet", "gap_m", "--metric", "whirl_ratio", "--svg"],
                        capture_output=True, text=True, check=True)
    assert ok.stdout.strip().endswith(".svg")
    bad = subprocess.run([sys.executable, "-m", "engine", "plot", str(smoke), "--x", "mu", "--y", "nonesuch"],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and "nonesuch" in bad.stderr


def test_regime_map_shows_failed_cases_and_refuses_ambiguous_maps():
    df = pd.DataFrame({"mu": [0.0, 0.1, 0.0, 0.1], "speed_hz": [1.0, 1.0, 2.0, 2.0],
                       "regime": ["no_contact", "diverged", "impacting", "backward_rolling"]})
    fig = plots.regime_map(df, "mu", "speed_hz")
    ax = fig.axes[0]
    assert len(ax.collections) == 2  # the mesh, and the crosses on the diverged case
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["no contact", "impacting", "backward rolling",
                                                                    "diverged"]
    with pytest.raises(ValueError, match="several cases"):
        plots.regime_map(pd.concat([df, df]), "mu", "speed_hz")


def test_run_command_prints_metrics_and_plots(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "engine", "run", "mu=0.3", "t_end_s=3", "--plot", "--out", str(tmp_path)],
                          capture_output=True, text=True, check=True)
    assert "regime" in proc.stdout and "whirl_ratio" in proc.stdout
    assert list(tmp_path.glob("case_*.png"))


def test_run_command_reruns_a_sweep_case(smoke):
    df = pd.read_parquet(smoke)
    row = df.iloc[5]
    proc = subprocess.run([sys.executable, "-m", "engine", "run", "--case-id", row["_case_id"][:8], "--sweep", str(smoke)],
                          capture_output=True, text=True, check=True)
    assert row["_case_id"] in proc.stdout
    regime_line = next(line for line in proc.stdout.splitlines() if line.strip().startswith("regime "))
    assert regime_line.split()[1] == row["regime"]
    amp_line = next(line for line in proc.stdout.splitlines() if line.strip().startswith("amp_max_m "))
    assert float(amp_line.split()[1]) == pytest.approx(row["amp_max_m"], rel=1e-5)


def test_run_command_rejects_bad_parameters():
    proc = subprocess.run([sys.executable, "-m", "engine", "run", "gap_mm=-1"], capture_output=True, text=True)
    assert proc.returncode == 2 and "gap_mm" in proc.stderr and "-1" in proc.stderr


def test_plot_draws_one_map_per_initial_state(tmp_path):
    from engine import cli

    path = tmp_path / "m.toml"
    path.write_text("""
name = "m"
[solver]
t_end_s = 0.3
[initial.pushed]
radius_mm = 0.5
whirl_hz = 2.0
[[grid]]
name = "cs"
[grid.axes]
mu = [0.02, 0.3]
speed_hz = [2.29, 3.0]
initial = ["rest", "pushed"]
""")
    assert cli.main(["sweep", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    assert cli.main(["plot", str(tmp_path / "out")]) == 0
    names = sorted(p.name for p in (tmp_path / "out" / "_figures").glob("*_regimes.png"))
    assert names == ["cs_pushed_regimes.png", "cs_rest_regimes.png"]


@pytest.mark.parametrize("make, words", [
    (lambda d: d.mkdir(), ["no _manifest.json", "not a folder this engine wrote"]),
    (lambda d: None, ["no such folder"]),
])
def test_plot_refuses_a_folder_without_results(tmp_path, capsys, make, words):
    from engine import cli

    make(tmp_path / "empty")
    assert cli.main(["plot", str(tmp_path / "empty")]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and all(w in err for w in words), err


def test_plot_compare_draws_where_two_maps_of_the_same_grids_differ(tmp_path, capsys):
    """The smoke map against itself with twice the unbalance: the figure counts the cells whose
    regime changed, and that count is the data's."""
    from engine import cli
    from engine.analysis import paired_cells

    text = open("sweeps/smoke.toml").read()
    soft = tmp_path / "soft.toml"
    soft.write_text(text.replace('name = "smoke"', 'name = "soft"').replace(
        'contact_model = "consistent"', 'contact_model = "consistent"\nm_e = 0.06'))
    stiff_dir, soft_dir = tmp_path / "smoke", tmp_path / "soft"
    run_sweep(load_config("sweeps/smoke.toml"), out=stiff_dir, workers=2, progress=False)
    run_sweep(load_config(soft), out=soft_dir, workers=2, progress=False)
    pairs = paired_cells(pd.read_parquet(soft_dir), pd.read_parquet(stiff_dir))
    assert len(pairs) == 13 and set(pairs.columns) >= {"regime_a", "regime_b", "valid"}
    differ = int((pairs["regime_a"] != pairs["regime_b"]).sum())
    assert 0 < differ < 13  # a larger unbalance moves some cells, not all
    capsys.readouterr()
    assert cli.main(["plot", str(stiff_dir), "--compare", str(soft_dir)]) == 0
    written = capsys.readouterr().out.split()
    # runup_slow is one cell: no map, as in the standard set
    assert {p.rsplit("/", 1)[-1] for p in written} == {"compare_soft_constant_speed.png", "compare_soft_runup.png"}
    panel = pairs[(pairs["grid"] == "constant_speed") & np.isclose(pairs["gap_m"], 0.9e-3)]
    fig = plots.difference_map(panel, "mu", "speed_hz", names=("soft", "smoke"))
    n = int((panel["regime_a"] != panel["regime_b"]).sum())
    assert fig.axes[0].get_title() == f"{n} of 4 cells differ"
    assert cli.main(["plot", str(stiff_dir), "--compare", str(tmp_path)]) == 2  # not a sweep folder

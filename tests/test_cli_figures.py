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
    proc = subprocess.run([sys.executable, "-m", "engine", "run", "--case-id", row["_case_id"][:8], "--sweep", str(smoke),
                           "--full"], capture_output=True, text=True, check=True)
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


def _grid_frame():
    """A 3 x 3 x 2 constant-speed map: whirl ratios of both signs, one invalid cell."""
    mu, speed, gap = np.meshgrid([0.0, 0.1, 0.2], [1.0, 2.29, 12.0], [0.5e-3, 0.9e-3], indexing="ij")
    n = mu.size
    ratio = np.where(speed.ravel() > 2, -50.0 * (1 + gap.ravel() * 1e3), 1.0)
    return pd.DataFrame({"mu": mu.ravel(), "speed_hz": speed.ravel(), "gap_m": gap.ravel(), "whirl_ratio": ratio,
                         "win_amp_max_m": np.linspace(1e-4, 2e-3, n), "omega_c_hz": np.full(n, 2.25),
                         "valid": np.arange(n) != 4, "regime": ["impacting"] * n})


def test_a_faceted_metric_figure_has_one_colour_scale_and_says_how_many_cells_are_invalid():
    from matplotlib.collections import QuadMesh
    from matplotlib.colors import TwoSlopeNorm, to_rgba

    df = _grid_frame()
    fig = plots.faceted(plots.metric_map, df, "mu", "speed_hz", "gap_m", metric="win_amp_max_m")
    meshes = [c for ax in fig.axes[:2] for c in ax.collections if isinstance(c, QuadMesh)]  # the panels
    assert len(meshes) == 2 and len({(m.norm.vmin, m.norm.vmax) for m in meshes}) == 1
    # Lengths are drawn in mm, as the label says.
    assert meshes[0].norm.vmin == df.win_amp_max_m.min() * 1e3 and meshes[0].norm.vmax == df.win_amp_max_m.max() * 1e3
    bars = [ax for ax in fig.axes if ax.get_ylabel().startswith("win amp max (mm)")]
    assert len(bars) == 1 and "grey" not in bars[0].get_ylabel()  # every cell has a value
    (legend,) = fig.legends  # one, for every panel
    assert [t.get_text() for t in legend.get_texts()] == ["invalid (see invalid_reason): 1 cell"]
    assert [ax.get_title() for ax in fig.axes[:2]] == ["radial gap δ (mm) = 0.5", "radial gap δ (mm) = 0.9"]
    signed = plots.faceted(plots.metric_map, df, "mu", "speed_hz", "gap_m", metric="whirl_ratio")
    mesh = next(c for c in signed.axes[0].collections if isinstance(c, QuadMesh))
    assert isinstance(mesh.norm, TwoSlopeNorm) and mesh.norm.vcenter == 0.0 and mesh.cmap.name.startswith("RdBu_r")
    assert mesh.norm.vmin == -50.0 * 1.9 and mesh.norm.vmax == 1.0  # each side of 0 its own slope
    (bar,) = [ax for ax in signed.axes if ax.get_ylabel().startswith("whirl ratio")]
    ticks = bar.get_yticks()
    assert (ticks < 0).sum() >= 2 and (ticks > 0).sum() >= 2  # the short side is read too
    one = df[df.gap_m == 0.5e-3]
    # A closed form that does not apply to a cell leaves it without a value: grey, not white (0: as predicted).
    deviation = (one.whirl_ratio / 100).where(one.whirl_ratio < 0)  # only the backward cells have one
    dev = plots.metric_map(one.assign(dev_roll_fn=deviation), "mu", "speed_hz", "dev_roll_fn")
    labels = [ax.get_ylabel().replace("\n", " ") for ax in dev.axes]  # wrapped to the panel's height
    (label,) = [text for text in labels if "relative deviation from the closed form" in text]
    assert label.endswith("grey: no value")
    mesh = next(c for c in dev.axes[0].collections if isinstance(c, QuadMesh))
    assert mesh.cmap.get_bad() == pytest.approx(to_rgba(plots.MISSING_COLOUR))
    assert to_rgba(plots.MISSING_COLOUR) != pytest.approx(mesh.cmap(mesh.norm(0.0)))


def test_a_speed_axis_marks_the_critical_speed_and_reads_in_plain_numbers():
    df = _grid_frame()
    ax = plots.regime_map(df[df.gap_m == 0.5e-3], "mu", "speed_hz").axes[0]
    assert ax.get_yscale() == "log" and {1.0, 2.0, 5.0, 10.0} <= set(ax.get_yticks())
    assert any(list(line.get_ydata()) == [2.25, 2.25] for line in ax.lines)  # the dashed omega_c
    assert ax.get_xlabel() == "friction coefficient μ" and ax.get_ylabel() == "spin speed Ω (Hz)"


def test_the_case_figure_says_whether_the_case_is_valid(tmp_path):
    import engine

    row, traj = engine.simulate(mu=0.2, gap_mm=0.9, speed_hz=2.29, t_end_s=1.0, record=1e-3)
    fig = plots.case_figure(traj, row, 0.9e-3)
    title = fig._suptitle.get_text()
    assert (f"INVALID: {row['invalid_reason']}" in title) != row["valid"]
    # The one trust answer: the title says trusted exactly where the map's trusted_cells does.
    from engine.analysis import trusted_cells

    trusted = bool(trusted_cells(pd.DataFrame([row])).iloc[0])
    assert title.endswith("; trusted") == trusted and ("NOT TRUSTED: " in title) != trusted
    # The spectrum marks the model's frequency limit on the side the case whirls.
    spectrum_ax = fig.axes[-1] if "frequency" in fig.axes[-1].get_xlabel() else next(
        a for a in fig.axes if "frequency" in a.get_xlabel())
    side = 1.0 if row["whirl_direction"] == "forward" else -1.0
    assert any(list(line.get_xdata()) == [side * row["model_max_hz"]] * 2 for line in spectrum_ax.lines)
    assert "model max" in [t.get_text() for t in spectrum_ax.texts]


def test_the_case_figure_draws_the_window_the_labels_were_judged_on():
    import engine

    # A settled case that stopped early: its window opened where it settled (4.0 s), not at half
    # of its 5-s run, where a fraction of t_final would put it.
    row, traj = engine.simulate(mu=0.2, speed_hz=2.29, t_end_s=20.0, settle_window_s=0.5, settle_stop=1, record=2e-3)
    assert row["win_start_s"] > 0.7 * row["t_final_s"]
    orbit_ax = plots.case_figure(traj, row, 0.9e-3).axes[0]
    assert len(orbit_ax.lines[0].get_xdata()) == int((traj["t_s"] >= row["win_start_s"]).sum())
    assert orbit_ax.get_title() == f"orbit (analysis window, from {row['win_start_s']:.3g} s)"
    # Where the window never opened, the orbit is the whole run and says so.
    orbit_ax = plots.case_figure(traj, {**row, "win_start_s": float("nan")}, 0.9e-3).axes[0]
    assert len(orbit_ax.lines[0].get_xdata()) == len(traj)
    assert "never opened" in orbit_ax.get_title()


def test_plot_valid_only_does_not_replace_the_full_figure(smoke):
    from engine import cli

    assert cli.main(["plot", str(smoke)]) == 0
    assert cli.main(["plot", str(smoke), "--valid-only"]) == 0
    names = {p.name for p in (smoke / "_figures").iterdir()}
    assert {"constant_speed_whirl_ratio.png", "constant_speed_whirl_ratio_valid_only.png"} <= names


def test_the_spectrum_shows_the_spin_lines_and_the_run_up_curves_the_gaps():
    t = np.arange(0, 4.0, 1e-3)
    spin_hz, whirl_hz = 7.0, -3.0  # the strongest line at -3 Hz: "twice it" would have cut 1X off
    z = 1e-4 * np.exp(2j * np.pi * whirl_hz * t) + 2e-5 * np.exp(2j * np.pi * spin_hz * t)
    traj = pd.DataFrame({"t_s": t, "x_m": z.real, "y_m": z.imag, "omega_rad_s": 2 * np.pi * spin_hz})
    ax = plots.full_spectrum(traj, marks={"rig": -23.0}).axes[0]
    lo, hi = ax.get_xlim()
    assert hi >= 1.2 * spin_hz and lo <= -23.0  # both 1X lines and the marked frequency in view
    assert {round(line.get_xdata()[0], 6) for line in ax.lines[1:]} >= {0.0, spin_hz, -spin_hz, -23.0}
    curves = pd.DataFrame({"torque_scale": 0.1, "speed_hz": np.linspace(0, 8, 50), "r_m": np.linspace(0, 1e-3, 50)})
    ax = plots.runup_curves(curves, 2.25, gaps_m=[0.9e-3, 0.5e-3]).axes[0]
    assert {line.get_ydata()[0] for line in ax.lines if line.get_linestyle() == ":"} == {0.5, 0.9}


def test_a_torque_axis_reads_in_per_cent():
    df = pd.DataFrame({"mu": np.repeat([0.0, 0.2], 2), "torque_scale": np.tile([0.01, 0.03], 2),
                       "regime": "impacting", "valid": True})
    ax = plots.regime_map(df, "mu", "torque_scale").axes[0]
    assert [t.get_text() for t in ax.get_yticklabels()] == ["1 %", "3 %"]
    assert ax.get_ylabel() == "motor-torque scale s (%)"


def test_a_grid_named_for_its_drive_is_named_once(smoke):
    from engine.figures import standard_figures

    import matplotlib.pyplot as plt

    titles = []
    original = plt.Figure.suptitle
    try:
        plt.Figure.suptitle = lambda self, text, **kw: titles.append(text) or original(self, text, **kw)
        standard_figures(smoke)
    finally:
        plt.Figure.suptitle = original
    assert "smoke: constant_speed regimes" in titles and not any("(constant_speed)" in t for t in titles)
    assert any(t.startswith("smoke: runup (motor) ") for t in titles)


def test_plot_writes_where_and_in_the_formats_asked(smoke, tmp_path, capsys):
    from engine import cli

    out = tmp_path / "figs"
    assert cli.main(["plot", str(smoke), "--grid", "constant_speed", "--x", "mu", "--y", "speed_hz", "--facet",
                     "gap_m", "--out", str(out), "--format", "pdf,svg"]) == 0
    assert sorted(p.suffix for p in out.iterdir()) == [".pdf", ".svg"]
    assert (out / "map_constant_speed_regimes_mu_speed_hz_gap_m.pdf").read_bytes()[:4] == b"%PDF"
    assert cli.main(["plot", str(smoke), "--format", "gif"]) == 2
    assert "--format 'gif': one of png, svg, pdf" in capsys.readouterr().err


@pytest.mark.parametrize("argv, words", [
    (["mu=0.1", "mu=0.2"], ["mu is given twice (mu=0.1 and mu=0.2)"]),
    (["mu=1_0"], ["mu=1_0: write the number without underscores (10"]),
    (["--case-id", "591c973c"], ["--case-id 591c973c needs --sweep, the map folder"]),
    (["--sweep", "results/friction"], ["--sweep results/friction is read with --case-id"]),
])
def test_run_refuses_what_it_cannot_read_in_one_line(argv, words, capsys):
    from engine import cli

    assert cli.main(["run", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and all(w in err for w in words), err


def test_run_reads_a_maps_listed_parts_and_refuses_a_folder_that_is_none(smoke, tmp_path, capsys):
    """``--sweep`` reads the map as ``rubmap status`` counts it: a foreign file beside the listed parts
    (here a copy of one, every case id twice over) is not read; a folder the engine did not write is
    refused in one line; an override of a case is titled as one."""
    import shutil

    from engine import cli

    copy = tmp_path / "map"
    shutil.copytree(smoke, copy)
    part = sorted(copy.glob("part-*.parquet"))[0]
    shutil.copy(part, copy / "foreign.parquet")
    case = pd.read_parquet(part).iloc[0]["_case_id"]
    assert cli.main(["run", "--case-id", case[:8], "--sweep", str(copy)]) == 0
    assert capsys.readouterr().out.splitlines()[0] == f"case {case}"
    assert cli.main(["run", "--case-id", case[:8], "--sweep", str(copy), "mu=0.25"]) == 0
    assert capsys.readouterr().out.splitlines()[0] == f"case {case} with mu=0.25 (an override: not the map's cell)"
    (tmp_path / "plain").mkdir()
    assert cli.main(["run", "--case-id", case[:8], "--sweep", str(tmp_path / "plain")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "not a folder this engine wrote" in err, err


def test_the_docs_case_id_is_the_flagships_dry_cell():
    """docs/figures.md's ``--case-id`` example is a real case of the flagship map, the dry experiment's
    cell, as the docs say: ids hash a case's parameter and settings vectors, so the plan gives them."""
    import re
    from pathlib import Path

    from engine.model.params import NAMES
    from engine.sweep.grid import Plan

    docs = (Path(__file__).parents[1] / "docs" / "figures.md").read_text()
    quoted = re.search(r"rubmap run --case-id ([0-9a-f]+) --sweep results/friction", docs).group(1)
    assert f"`{quoted}` above is the flagship's dry experiment's cell (12 Hz, 0.9 mm, μ 0.3, from" in docs
    plan = Plan(load_config("sweeps/friction.toml"))
    found = []
    for block in plan.blocks:
        P, ids = plan.block_cases(block)
        grid = plan.config.grids[block.grid].name
        for p, case in zip(P, ids):
            if case.startswith(quoted):
                found.append((grid, dict(zip(NAMES, p))))
    assert len(found) == 1
    grid, p = found[0]
    assert grid == "constant_speed" and p["mu"] == pytest.approx(0.3) and p["gap_m"] == pytest.approx(0.9e-3)
    assert p["speed_hz"] == pytest.approx(12.0) and p["x0_m"] == p["y0_m"] == p["vx0_m_s"] == p["vy0_m_s"] == 0.0


def test_run_says_its_verdict_first_and_a_unit_on_every_line(capsys):
    """The line after the title is the map's own trust answer (``analysis.trusted_cells``) with each
    reason; the brief view is the label and the numbers it rests on; ``--full`` is every column, each
    with its unit (the map's, ``column_info``)."""
    import engine
    from engine import cli
    from engine.analysis import trusted_cells
    from engine.io.parquet import column_info

    given = ["rig=paper", "mu=0.3", "speed_hz=12", "t_end_s=1"]
    row = engine.simulate(rig="paper", mu=0.3, speed_hz=12, t_end_s=1)
    assert not trusted_cells(pd.DataFrame([row])).iloc[0] and row["valid"] and not row["in_model_range"]
    assert cli.main(["run", *given]) == 0
    brief = capsys.readouterr().out.splitlines()
    assert brief[1] == (f"verdict: NOT TRUSTED: beyond the model's range ({row['range_freq_hz']:.0f} Hz > "
                        f"{row['model_max_hz']:.1f} Hz)")
    assert [line.split()[0] for line in brief[2:-1]] == list(cli.BRIEF_COLUMNS)
    assert cli.main(["run", *given, "--full"]) == 0
    full = capsys.readouterr().out.splitlines()
    assert full[1] == brief[1] and len(full) == len(row) + 2
    info = column_info()
    for line, (name, value) in zip(full[2:], row.items()):
        unit = info[name][0] if name in info else {"status": "-", "runtime_s": "s"}[name]
        assert line.split()[0] == name and line.endswith(f"  {unit}") and unit, line
    trusted = ["rig=paper", "mu=0.3", "gap_mm=0.9", "speed_hz=12", "t_end_s=4"]
    assert cli.main(["run", *trusted]) == 0
    assert capsys.readouterr().out.splitlines()[1] == "verdict: trusted"

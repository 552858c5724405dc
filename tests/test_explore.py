"""``rubmap explore``: the map served on 127.0.0.1, clicked in a real (headless) Chromium."""
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from engine.io.config import load_config
from engine.sweep.run import run_sweep

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


def _serve(folder):
    """``rubmap explore folder`` in a process of its own: (url, process)."""
    proc = subprocess.Popen([sys.executable, "-m", "engine", "explore", str(folder)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=ROOT)
    line = proc.stdout.readline()
    assert line.startswith("rubmap explore: http://127.0.0.1:"), line + proc.stderr.read()
    return line.split()[2], proc


@pytest.fixture(scope="module")
def page_of_smoke(tmp_path_factory):
    if CHROMIUM is None:
        pytest.skip("no Chromium: apt-get install chromium (.ci/run installs it)")
    folder = tmp_path_factory.mktemp("explore") / "smoke"
    run_sweep(load_config(ROOT / "sweeps" / "smoke.toml"), out=folder, workers=2, progress=False)
    url, proc = _serve(folder)
    try:
        yield folder, url, proc
    finally:
        proc.terminate()
        proc.wait(timeout=30)


MAP_READY = ("() => window.Bokeh && Bokeh.documents.length > 0 && "
             "Bokeh.index.find_one(Bokeh.documents[0].get_model_by_name('map')) != null")
#: The pixel of the first cell, from the map's own scales, the case id it is and the map's title.
FIRST_CELL = """() => {
    const doc = Bokeh.documents[0];
    const fig = doc.get_model_by_name("map");
    const cells = doc.get_model_by_name("cells");
    const view = Bokeh.index.find_one(fig);
    const x = cells.data.x[0], y = cells.data.y[0];
    const sx = view.frame.x_scale.compute(x), sy = view.frame.y_scale.compute(y);
    const box = view.canvas_view.el.getBoundingClientRect();
    return {px: box.left + sx, py: box.top + sy, id: cells.data.case_id[0], n: cells.data.x.length,
            title: fig.title.text};
}"""


def _open_map(browser, url):
    """A new page of ``url`` once its map is drawn, and its first cell (``FIRST_CELL``)."""
    page = browser.new_page(viewport={"width": 1500, "height": 1100})
    page.goto(url)
    page.wait_for_function(MAP_READY, timeout=60_000)
    return page, page.evaluate(FIRST_CELL)


def _case_text(page) -> str:
    return page.evaluate("() => Bokeh.documents[0].get_model_by_name('case').text")


def test_clicking_a_cell_shows_that_case_run_again(page_of_smoke):
    from playwright.sync_api import sync_playwright

    folder, url, server = page_of_smoke
    df = pd.read_parquet(folder)
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        page, where = _open_map(browser, url)
        assert where["n"] == 4 and "of 4 cells not trusted (hatched)" in where["title"]  # one gap's 2 x 2 cells
        legend = page.evaluate("() => Bokeh.documents[0].get_model_by_name('legend').text")
        page.mouse.click(where["px"], where["py"])
        page.wait_for_function(f"() => Bokeh.documents[0].get_model_by_name('case').text.includes('{where['id']}') "
                               "&& !Bokeh.documents[0].get_model_by_name('case').text.startsWith('running')",
                               timeout=120_000)
        text = _case_text(page)
        orbit_points = page.evaluate("() => Bokeh.documents[0].get_model_by_name('orbit').renderers[0]"
                                     ".data_source.data.x.length")
        spectrum_points = page.evaluate("() => Bokeh.documents[0].get_model_by_name('spectrum').renderers[0]"
                                        ".data_source.data.f.length")
        marks = page.evaluate("() => { const d = Bokeh.documents[0].get_model_by_name('marks').data; "
                              "return Array.from(d.name).map((n, i) => [n, d.f[i]]); }")
        shot = ROOT / "docs" / "explore.png"
        if os.environ.get("RUBMAP_WRITE_SCREENSHOT"):
            page.screenshot(path=str(shot), full_page=True)
        browser.close()
    row = df[df["_case_id"] == where["id"]].iloc[0]
    panel = df[(df.grid == row.grid) & (df.gap_m == row.gap_m)]
    assert all(name.replace("_", " ") in legend for name in panel["regime"].unique())  # the colours explained
    assert f"mu = {row.mu:g}" in text and f"gap_m = {row.gap_m:g}" in text and row["regime"] in text
    # The one trust answer (engine.analysis.trust_text), as the case figure and rubmap run give it.
    from engine.analysis import trust_text

    assert f"<b>{trust_text(row)}</b>" in text
    assert "run again" not in text  # the same engine gives the same regime
    assert orbit_points > 1000 and spectrum_points >= 5  # a short smoke run: a coarse spectrum
    spin = row["speed_hz"] if row["drive"] == "constant_speed" else row["speed_mean_hz"]
    lines = dict(marks)
    assert round(lines["+1X"], 6) == round(spin, 6) and round(lines["-1X"], 6) == round(-spin, 6)
    # The model's frequency limit, on the side the case whirls, wherever the spectrum reaches it.
    side = 1.0 if row["whirl_direction"] == "forward" else -1.0
    assert set(lines) <= {"+1X", "-1X", "model max"} and lines.get("model max", side * row.model_max_hz) == pytest.approx(
        side * row.model_max_hz)
    assert server.poll() is None  # still serving


SLOW = """# One cell whose case takes seconds (a step of at most 1 us): long enough to open a page meanwhile.
name = "slow"
[solver]
t_end_s = 5.0
h_max_s = 1e-6
[[grid]]
name = "constant_speed"
drive = "constant_speed"
[grid.axes]
mu = [0.0]
gap_mm = [2.0]
speed_hz = [1.0]
"""


def test_a_second_page_opens_while_a_clicked_case_runs(tmp_path):
    """The case runs on a worker thread: the server's event loop serves a new page meanwhile.  Were
    the run on the loop, the second page could load only after it, and the first page would no
    longer say it is running."""
    from playwright.sync_api import sync_playwright

    if CHROMIUM is None:
        pytest.skip("no Chromium: apt-get install chromium (.ci/run installs it)")
    config = tmp_path / "slow.toml"
    config.write_text(SLOW)
    run_sweep(load_config(config), out=tmp_path / "slow", workers=1, progress=False)
    url, server = _serve(tmp_path / "slow")
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
            first, where = _open_map(browser, url)
            first.mouse.click(where["px"], where["py"])
            first.wait_for_function("() => Bokeh.documents[0].get_model_by_name('case').text.startsWith('running')",
                                    timeout=30_000)
            second, second_where = _open_map(browser, url)
            assert _case_text(first).startswith(f"running case {where['id']}")  # still running: the loop was free
            assert second_where["id"] == where["id"]
            first.wait_for_function(f"() => Bokeh.documents[0].get_model_by_name('case').text.includes('<b>case "
                                    f"{where['id']}')", timeout=120_000)
            browser.close()
    finally:
        server.terminate()
        server.wait(timeout=30)


def test_explore_refuses_what_is_not_a_sweep_map(tmp_path, capsys):
    from engine import cli

    assert cli.main(["explore", str(tmp_path / "nothing")]) == 2
    assert "error:" in capsys.readouterr().err


@pytest.fixture(scope="module")
def smoke_map(tmp_path_factory):
    folder = tmp_path_factory.mktemp("explore_map") / "smoke"
    run_sweep(load_config(ROOT / "sweeps" / "smoke.toml"), out=folder, workers=2, progress=False)
    return folder


def _damaged(smoke_map, tmp_path, how):
    folder = tmp_path / "map"
    shutil.copytree(smoke_map, folder)
    first = sorted(folder.glob("part-*.parquet"))[0]
    if how == "a foreign unlisted part":
        shutil.copy(first, folder / "part-00099.parquet")
    elif how == "a truncated part":
        first.write_bytes(first.read_bytes()[:100])
    elif how == "a lost list":
        (folder / "_parts.jsonl").unlink()
    elif how == "a lost manifest":
        (folder / "_manifest.json").unlink()
    return folder


@pytest.mark.parametrize("how, words", [
    ("a foreign unlisted part", ["part-00099.parquet", "rubmap repair"]),
    ("a truncated part", ["part-00000.parquet", "rubmap repair"]),
    ("a lost list", ["damaged", "_parts.jsonl", "rubmap repair"]),
    ("a lost manifest", ["damaged: _manifest.json is missing", "rubmap repair", "--config CONFIG"]),
])
def test_explore_refuses_a_folder_status_calls_damaged_in_one_line(smoke_map, tmp_path, capsys, how, words):
    from engine import cli

    folder = _damaged(smoke_map, tmp_path, how)
    assert cli.main(["explore", str(folder)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and all(w in err for w in words), err


def test_the_page_and_plot_read_the_listed_parts_only(smoke_map, tmp_path, capsys):
    from engine import cli
    from engine.io.report import read_map

    folder = _damaged(smoke_map, tmp_path, "a foreign unlisted part")
    assert len(pd.read_parquet(folder)) > len(pd.read_parquet(smoke_map))  # pandas would read the extra copy
    df = read_map(folder)
    assert len(df) == len(pd.read_parquet(smoke_map)) and not df["_case_id"].duplicated().any()
    # The copy's rows would put two cases on each of its cells, which a map refuses to draw.
    assert cli.main(["plot", str(folder), "--grid", "constant_speed", "--x", "mu", "--y", "speed_hz",
                     "--facet", "gap_m", "--out", str(tmp_path / "figures")]) == 0
    assert "part-00099.parquet" in capsys.readouterr().err  # and the foreign file is named


@pytest.mark.parametrize("port, words", [(70000, "a port is a number from 1 to 65535"), ("taken", "cannot listen there")])
def test_explore_refuses_a_port_it_cannot_listen_on_in_one_line(smoke_map, capsys, port, words):
    import socket

    from engine import cli

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        number = taken.getsockname()[1] if port == "taken" else port
        assert cli.main(["explore", str(smoke_map), "--port", str(number)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"--port {number}: {words}" in err, err


def _page(folder):
    from bokeh.document import Document

    from engine.explore import Page, page_rows
    from engine.io.report import read_map
    from engine.figures import sweep_config

    return Page(folder, page_rows(read_map(folder)), sweep_config(folder), Document())


def test_the_pages_speed_or_torque_axis_is_log_where_the_static_maps_is(smoke_map):
    """The run-up grid's torque scales 0.1 and 1 span a factor 10: a log axis ticked at each value in
    per cent, as ``plots._set_scale`` draws it; the smoke map's speeds 2.29 and 6 are linear there too."""
    from bokeh.models import LinearScale, LogScale

    from engine import plots

    page = _page(smoke_map)
    assert page.grid_select.value == "constant_speed" and isinstance(page.map_fig.y_scale, LinearScale)
    speeds = np.sort(page.df[page.df.grid == "constant_speed"]["speed_hz"].unique())
    assert not plots.is_log_spread(speeds)
    page.grid_select.value = "runup"
    axis = page.map_fig.yaxis[0]
    assert isinstance(page.map_fig.y_scale, LogScale) and list(axis.ticker.ticks) == [0.1, 1.0]
    assert axis.major_label_overrides == {0.1: "10 %", 1.0: "100 %"} and axis.axis_label == plots.label("torque_scale")
    # The cells' edges are the static map's, geometric on a log axis: each cell holds its value.
    cells = page.cells.data
    assert all(b < y < t for b, y, t in zip(cells["bottom"], cells["y"], cells["top"]))


def test_the_filter_shows_trusted_or_untrusted_cells_and_the_legend_counts_each_mark(smoke_map):
    from engine.analysis import trusted_cells, untrusted_marks
    from engine.plots import UNTRUSTED_HATCHES

    page = _page(smoke_map)
    panel = page.df[(page.df.grid == "constant_speed") & np.isclose(page.df.gap_m * 1e3, float(page.facet_select.value))]
    trusted = trusted_cells(panel)
    counts = {}
    for show in ("all cells", "trusted cells only", "untrusted cells only"):
        page.show_select.value = show
        counts[show] = len(page.cells.data["case_id"])
    assert counts == {"all cells": len(panel), "trusted cells only": int(trusted.sum()),
                      "untrusted cells only": int((~trusted).sum())}
    marks = untrusted_marks(panel).sum()
    for mark, (_, words) in UNTRUSTED_HATCHES.items():
        assert (f"{words}: {marks[mark]}" in page.legend.text) == bool(marks[mark])


def test_a_selection_no_cell_has_is_ignored(smoke_map):
    page = _page(smoke_map)
    before = page.case.text
    for indices in ([99], [-1], []):
        page.cells.selected.indices = indices
        assert page.case.text == before and page.pending is None


def test_the_page_hatches_each_reason_as_the_static_maps_do(smoke_map):
    """A cell beyond the model's range takes the '\\' hatch, one beyond the rig's strength also the
    rig's dots, an invalid one '/', a trusted one none: the page's letters for plots.UNTRUSTED_HATCHES."""
    from engine import explore
    from engine.plots import _edges

    from engine.io.report import read_map

    df = read_map(smoke_map)
    panel = df[df.grid == "constant_speed"].sort_values(["gap_m", "speed_hz", "mu"]).head(4).copy()
    panel["valid"] = [True, True, True, False]
    panel["in_model_range"] = [True, False, False, True]
    panel["within_rig_limits"] = [True, True, False, True]
    xs, ys = np.sort(panel.mu.unique()), np.sort(panel.speed_hz.unique())
    cells = explore._cells(explore.page_rows(panel), "mu", "speed_hz", "regime", (xs, _edges(xs), ys, _edges(ys)))
    assert cells["hatch"] == [" ", "\\", "\\", "/"] and cells["rig_hatch"] == [" ", " ", ".", " "]
    assert cells["trust"][0] == "trusted" and cells["trust"][2].startswith("NOT TRUSTED: beyond the model's range")

"""``rubmap explore``: the map served on 127.0.0.1, clicked in a real (headless) Chromium."""
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from engine.io.config import load_config
from engine.sweep.run import run_sweep

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture(scope="module")
def page_of_smoke(tmp_path_factory):
    if CHROMIUM is None:
        pytest.skip("no Chromium: apt-get install chromium (.ci/run installs it)")
    folder = tmp_path_factory.mktemp("explore") / "smoke"
    run_sweep(load_config(ROOT / "sweeps" / "smoke.toml"), out=folder, workers=2, progress=False)
    proc = subprocess.Popen([sys.executable, "-m", "engine", "explore", str(folder)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        line = proc.stdout.readline()
        assert line.startswith("rubmap explore: http://127.0.0.1:"), line + proc.stderr.read()
        yield folder, line.split()[2], proc
    finally:
        proc.terminate()
        proc.wait(timeout=30)


def test_clicking_a_cell_shows_that_case_run_again(page_of_smoke):
    from playwright.sync_api import sync_playwright

    folder, url, server = page_of_smoke
    df = pd.read_parquet(folder)
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        page = browser.new_page(viewport={"width": 1500, "height": 1100})
        page.goto(url)
        page.wait_for_function("() => window.Bokeh && Bokeh.documents.length > 0 && "
                               "Bokeh.index.find_one(Bokeh.documents[0].get_model_by_name('map')) != null",
                               timeout=60_000)
        # The pixel of the first cell's centre, from the map's own scales, and a real mouse click there.
        where = page.evaluate("""() => {
            const doc = Bokeh.documents[0];
            const fig = doc.get_model_by_name("map");
            const cells = doc.get_model_by_name("cells");
            const view = Bokeh.index.find_one(fig);
            const x = cells.data.x[0], y = cells.data.y[0];
            const sx = view.frame.x_scale.compute(x), sy = view.frame.y_scale.compute(y);
            const box = view.canvas_view.el.getBoundingClientRect();
            return {px: box.left + sx, py: box.top + sy, id: cells.data.case_id[0], n: cells.data.x.length,
                    title: fig.title.text};
        }""")
        assert where["n"] == 4 and "of 4 cells invalid (hatched)" in where["title"]  # one gap's 2 x 2 cells
        page.mouse.click(where["px"], where["py"])
        page.wait_for_function(f"() => Bokeh.documents[0].get_model_by_name('case').text.includes('{where['id']}')",
                               timeout=120_000)
        text = page.evaluate("() => Bokeh.documents[0].get_model_by_name('case').text")
        orbit_points = page.evaluate("() => Bokeh.documents[0].get_model_by_name('orbit').renderers[0]"
                                     ".data_source.data.x.length")
        spectrum_points = page.evaluate("() => Bokeh.documents[0].get_model_by_name('spectrum').renderers[0]"
                                        ".data_source.data.f.length")
        marks = page.evaluate("() => Array.from(Bokeh.documents[0].get_model_by_name('spectrum').renderers[1]"
                              ".data_source.data.f)")
        shot = ROOT / "docs" / "explore.png"
        if os.environ.get("RUBMAP_WRITE_SCREENSHOT"):
            page.screenshot(path=str(shot), full_page=True)
        browser.close()
    row = df[df["_case_id"] == where["id"]].iloc[0]
    assert f"mu = {row.mu:g}" in text and f"gap_m = {row.gap_m:g}" in text and row["regime"] in text
    # The one trust answer (engine.analysis.trust_text), as the case figure and rubmap run give it.
    from engine.analysis import trust_text

    assert f"<b>{trust_text(row)}</b>" in text
    assert "run again" not in text  # the same engine gives the same regime
    assert orbit_points > 1000 and spectrum_points >= 5  # a short smoke run: a coarse spectrum
    spin = row["speed_hz"] if row["drive"] == "constant_speed" else row["speed_mean_hz"]
    assert sorted(round(abs(f), 6) for f in marks) == [round(spin, 6)] * 2  # +1X and -1X
    assert server.poll() is None  # still serving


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


def test_the_page_reads_the_listed_parts_only(smoke_map, tmp_path):
    from engine.explore import map_frame

    folder = _damaged(smoke_map, tmp_path, "a foreign unlisted part")
    assert len(pd.read_parquet(folder)) > len(pd.read_parquet(smoke_map))  # pandas would read the extra copy
    df = map_frame(folder)
    assert len(df) == len(pd.read_parquet(smoke_map)) and not df["_case_id"].duplicated().any()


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

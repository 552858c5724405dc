"""``rubmap explore RESULTS``: a map you can click, served on this machine only.

The page shows one sub-grid's map (its regime, or a metric, cell by cell, one gap at a time) on the
static maps' axes (a log speed axis where they have one), every cell that cannot be trusted hatched
for its reason as they draw it, with a legend and a filter.  Clicking a cell runs that case again,
from its row's own parameters and its grid's settings (``engine.figures.case_of_row``), in the same
compiled engine, and shows it as the case figure does: the orbit inside the clearance circle, R and
F_n over time, the whirl ratio, the full spectrum with the spin's +-1X and the model's frequency
limit, and the one trust answer (``engine.analysis.trust_text``).

The case runs on a worker thread (the kernels release the GIL), never on the server's event loop:
every other open page stays live while it runs.  The folder is read once, when the server starts:
a page is the map's rows already in memory, and a click reads nothing.

The page is a Bokeh server application (Python callbacks, no hand-written JavaScript), bound to
127.0.0.1: it serves the results folder to this machine's browser and nothing else.
"""
from __future__ import annotations

import functools
import math
import socket
import sys
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pandas as pd

from .analysis import trust_text, untrusted_marks, window_start
from .plots import (MISSING_COLOUR, REGIME_COLOURS, UNTRUSTED_HATCHES, display_scale, is_log_spread, is_signed, label,
                    log_ticks, metric_colormap, metric_norm, spectrum, spectrum_marks)

#: The metrics the page offers to colour by, after the regime.
METRIC_CHOICES = ("win_amp_max_m", "win_contact_fraction", "whirl_ratio", "win_fn_mean_n", "fn_max_n",
                  "slip_ratio", "backward_onset_s", "drive_torque_ratio", "shaft_shear_ratio")
#: Samples of a re-simulated case: enough for the spectrum of a backward rolling whirl at hundreds
#: of Hz, few enough to draw in the browser at once.
CASE_SAMPLES = 40_000
#: Which cells the map draws (the "show" filter): name -> the rows it keeps of a panel.
FILTERS = {"all cells": lambda trusted: trusted | ~trusted, "trusted cells only": lambda trusted: trusted,
           "untrusted cells only": lambda trusted: ~trusted}
#: Bokeh's hatch for each reason a cell is not trusted (``plots.UNTRUSTED_HATCHES``'s, in Bokeh's
#: letters); the rig's dots are a layer of their own, over the other two.
PAGE_HATCHES = {"invalid": "/", "beyond_model_range": "\\", "beyond_rig_strength": "."}
#: The legend's swatch of each hatch, drawn by the browser's CSS.
_SWATCHES = {"invalid": "repeating-linear-gradient(135deg, #222 0 1px, #fff 1px 5px)",
             "beyond_model_range": "repeating-linear-gradient(45deg, #222 0 1px, #fff 1px 5px)",
             "beyond_rig_strength": "radial-gradient(#222 1px, #fff 1.5px) 0 0 / 4px 4px"}


@functools.cache
def _runner() -> ThreadPoolExecutor:
    """The threads a click's case runs on, shared by every open page (two: a second click, from
    this page or another, does not wait for the first)."""
    return ThreadPoolExecutor(max_workers=2, thread_name_prefix="rubmap-explore-case")


def page_rows(df: pd.DataFrame) -> pd.DataFrame:
    """The map's rows with what every page shows of each, worked out once for all pages: the trust
    answer in words (``_trust``), whether it is trusted (``_trusted``) and each mark."""
    marks = untrusted_marks(df)
    return df.assign(_trust=[trust_text(row) for _, row in df.iterrows()], _trusted=~marks.any(axis=1),
                     **{f"_{mark}": marks[mark] for mark in marks})


def _cells(df: pd.DataFrame, x: str, y: str, colour: str, edges) -> dict:
    """The map's rectangles (on the static maps' cell edges, ``edges``: the panel's (xs, ex, ys, ey)),
    fill, hatches, and the row's identity and labels, for the plot's data source."""
    xs, ex, ys, ey = edges
    ix, iy = np.searchsorted(xs, df[x].to_numpy()), np.searchsorted(ys, df[y].to_numpy())
    if colour == "regime":
        fill, value = [REGIME_COLOURS.get(str(r), "#ffffff") for r in df["regime"]], df["regime"].astype(str).tolist()
    else:
        fill, value = _metric_colours(df, colour), (df[colour].to_numpy(dtype=float) * display_scale(colour)).tolist()
    hatch = np.where(df["_invalid"], PAGE_HATCHES["invalid"],
                     np.where(df["_beyond_model_range"], PAGE_HATCHES["beyond_model_range"], " "))
    return {"left": ex[ix], "right": ex[ix + 1], "bottom": ey[iy], "top": ey[iy + 1], "x": xs[ix], "y": ys[iy],
            "fill": fill, "hatch": hatch.tolist(),
            "rig_hatch": np.where(df["_beyond_rig_strength"], PAGE_HATCHES["beyond_rig_strength"], " ").tolist(),
            "case_id": df["_case_id"].astype(str).tolist(), "regime": df["regime"].astype(str).tolist(),
            "trust": df["_trust"].tolist(), "value": value, "mu": df["mu"].to_numpy(dtype=float),
            "torque_ratio": df["drive_torque_ratio"].to_numpy(dtype=float) if "drive_torque_ratio" in df
            else np.full(len(df), np.nan)}


def _metric_colours(df: pd.DataFrame, metric: str) -> list[str]:
    """Hex colours of a metric over the panel, on the static maps' own scale and colours
    (``plots.metric_norm``, ``plots.metric_colormap``): grey where a cell has no value."""
    from matplotlib.colors import to_hex

    norm, cmap = metric_norm(df, metric), metric_colormap(metric)
    values = df[metric].to_numpy(dtype=float) * display_scale(metric)
    return [to_hex(cmap(norm(v))) if np.isfinite(v) else to_hex(MISSING_COLOUR) for v in values]


def _swatch(background: str) -> str:
    return (f'<span style="display:inline-block;width:14px;height:10px;border:1px solid #666;'
            f'background:{background};margin:0 4px 0 10px"></span>')


def legend_html(panel: pd.DataFrame, colour: str) -> str:
    """The map's legend: the regimes' colours (or the metric's scale and its grey), then each hatch
    the panel has, with its count."""
    if colour == "regime":
        present = set(panel["regime"].astype(str))
        items = [_swatch(c) + name.replace("_", " ") for name, c in REGIME_COLOURS.items() if name in present]
    else:
        values = panel[colour].to_numpy(dtype=float) * display_scale(colour)
        finite = values[np.isfinite(values)]
        span = f"{finite.min():.4g} to {finite.max():.4g}" if len(finite) else "no values"
        items = [f"{label(colour)}: {span}" + (", diverging about 0" if is_signed(colour) else "")]
        if len(finite) < len(values):
            items.append(_swatch(MISSING_COLOUR) + "no value")
    for mark, (_, words) in UNTRUSTED_HATCHES.items():
        n = int(panel[f"_{mark}"].sum())
        if n:
            items.append(_swatch(_SWATCHES[mark]) + f"{words}: {n}")
    return "".join(items)


def _case_summary(row: pd.Series, params: dict) -> str:
    """The case view's heading: its id, the map's axes and labels, and whether it is trusted."""
    shown = ", ".join(f"{name} = {params[name]:g}" for name in ("mu", "gap_m", "speed_hz", "torque_scale")
                      if name in params and isinstance(params[name], float))
    return (f"<b>case {row['_case_id']}</b> ({row['grid']}): {shown}<br>regime <b>{row['regime']}</b>, "
            f"whirl {row['whirl_direction']}, {row['contact_regime']}; <b>{trust_text(row)}</b>")


def _rerun(params: dict, settings: dict, t_end: float):
    """A clicked case, run again with its samples recorded (on a worker thread)."""
    from .api import simulate

    return simulate(record=t_end / CASE_SAMPLES, **params, **settings)


def make_document(folder):
    """The Bokeh application of a results folder: ``doc`` -> the page (``Page``).  The folder's rows
    and config are read here, once."""
    from .figures import sweep_config
    from .io.report import read_map

    df, config = page_rows(read_map(folder)), sweep_config(folder)
    return lambda doc: Page(folder, df, config, doc)


class Page:
    """One open page: its widgets, the map's and the clicked case's data sources and figures."""

    def __init__(self, folder, df: pd.DataFrame, config, doc):
        from bokeh.layouts import column, row as bokeh_row
        from bokeh.models import ColumnDataSource, Div, Select

        self.folder, self.df, self.config, self.doc = folder, df, config, doc
        self.pending = None  # the case id whose run the case view waits for
        grids = [str(g) for g in df["grid"].astype(str).unique()]
        self.grid_select = Select(title="grid", value=grids[0], options=grids, name="grid")
        self.colour_select = Select(title="colour", value="regime", name="colour",
                                    options=["regime", *[m for m in METRIC_CHOICES if m in df.columns]])
        self.facet_select = Select(title="gap (mm)", name="gap")
        self.show_select = Select(title="show", value="all cells", options=list(FILTERS), name="show")
        self.cells = ColumnDataSource(name="cells")
        self.legend = Div(name="legend", width=620)
        self.case = Div(name="case", text="click a cell to run its case again", width=900)
        self.orbit_src, self.circle_src = ColumnDataSource(dict(x=[], y=[])), ColumnDataSource(dict(x=[], y=[]))
        self.time_src = ColumnDataSource(dict(t=[], r=[], fn=[], ratio=[]))
        self.spec_src = ColumnDataSource(dict(f=[], a=[]))
        self.marks_src = ColumnDataSource(dict(f=[], name=[], top=[], label_y=[], colour=[]), name="marks")
        self.map_fig = self._map_figure()
        self.cells.selected.on_change("indices", self.show_case)
        for widget in (self.grid_select, self.colour_select, self.facet_select, self.show_select):
            widget.on_change("value", lambda attr, old, new: self.refresh())
        case_figures = self._case_figures()
        self.refresh()
        doc.title = f"rubmap explore {folder}"
        orbit_fig, r_fig, fn_fig, ratio_fig, spec_fig = case_figures
        doc.add_root(column(bokeh_row(self.grid_select, self.colour_select, self.facet_select, self.show_select),
                            bokeh_row(column(self.map_fig, self.legend), column(self.case, orbit_fig)),
                            bokeh_row(column(r_fig, fn_fig, ratio_fig), spec_fig)))

    def _map_figure(self):
        from bokeh.models import HoverTool, TapTool
        from bokeh.plotting import figure

        map_fig = figure(name="map", width=620, height=480, x_axis_label=label("mu"), tools="tap,reset,save")
        cells = map_fig.quad(left="left", right="right", bottom="bottom", top="top", source=self.cells,
                             fill_color="fill", line_color="white", hatch_pattern="hatch", hatch_color="black",
                             hatch_alpha=0.6, name="cell_glyphs", nonselection_fill_alpha=0.55,
                             selection_line_color="black", selection_line_width=2)
        # The rig's dots over the other marks: a cell beyond the model's range and the rig's strength has both.
        map_fig.quad(left="left", right="right", bottom="bottom", top="top", source=self.cells, fill_alpha=0.0,
                     line_alpha=0.0, hatch_pattern="rig_hatch", hatch_color="black", hatch_alpha=0.8, name="rig_marks")
        map_fig.add_tools(HoverTool(renderers=[cells], tooltips=[
            ("mu", "@mu"), ("regime", "@regime"), ("value", "@value"), ("trust", "@trust"),
            ("drive torque / motor", "@torque_ratio")]))
        tap = map_fig.select_one(TapTool)
        tap.mode, tap.renderers = "replace", [cells]
        return map_fig

    def _case_figures(self):
        """The clicked case's orbit, R, F_n, whirl ratio and spectrum."""
        from bokeh.models import LabelSet
        from bokeh.plotting import figure

        orbit_fig = figure(title="orbit (analysis window), clearance circle", width=330, height=330,
                           match_aspect=True, x_axis_label="x (mm)", y_axis_label="y (mm)", name="orbit")
        orbit_fig.line("x", "y", source=self.orbit_src, line_width=0.5)
        orbit_fig.line("x", "y", source=self.circle_src, line_dash="dashed", color="black")
        r_fig = figure(title="R (mm)", width=560, height=160, name="radius")
        r_fig.line("t", "r", source=self.time_src, line_width=0.6)
        fn_fig = figure(title="F_n (N)", width=560, height=160, x_range=r_fig.x_range)
        fn_fig.line("t", "fn", source=self.time_src, line_width=0.6, color="firebrick")
        ratio_fig = figure(title="whirl ratio ψ'/Ω", width=560, height=160, x_range=r_fig.x_range, x_axis_label="t (s)")
        ratio_fig.line("t", "ratio", source=self.time_src, line_width=0.6, color="purple")
        spec_fig = figure(title="full spectrum of x + iy (< 0 backward): ±1X red, the model's frequency limit green",
                          width=560, height=240, x_axis_label="frequency (Hz)", y_axis_label="amplitude (mm)",
                          name="spectrum")
        spec_fig.line("f", "a", source=self.spec_src, line_width=0.7)
        spec_fig.segment(x0="f", x1="f", y0=0, y1="top", source=self.marks_src, line_dash="dashed", color="colour")
        # Below each line's top, inside the plot's range (which fits the lines, not their names).
        spec_fig.add_layout(LabelSet(x="f", y="label_y", text="name", source=self.marks_src, text_font_size="8pt",
                                     text_align="center", text_baseline="top"))
        return orbit_fig, r_fig, fn_fig, ratio_fig, spec_fig

    def grid_frame(self):
        df = self.df
        part = df[df["grid"].astype(str) == self.grid_select.value]
        y = "torque_scale" if (part["drive"].astype(str) == "motor").all() else "speed_hz"
        return part, y

    def refresh(self):
        """Draw the chosen grid, colour, gap and filter."""
        from bokeh.models import BasicTicker, FixedTicker, LinearScale, LogScale
        from .plots import _edges

        part, y = self.grid_frame()
        gaps = sorted(part["gap_m"].dropna().unique())
        options = [f"{g * 1e3:g}" for g in gaps]
        facet, colour = self.facet_select, self.colour_select.value
        if facet.value not in options:
            facet.options, facet.value = options, options[0]
        panel = part[np.isclose(part["gap_m"] * 1e3, float(facet.value))]
        xs, ys = np.sort(panel["mu"].unique()), np.sort(panel[y].unique())
        shown = panel[FILTERS[self.show_select.value](panel["_trusted"])]
        self.cells.data = _cells(shown, "mu", y, colour, (xs, _edges(xs), ys, _edges(ys)))
        log = is_log_spread(ys)
        self.map_fig.y_scale = LogScale() if log else LinearScale()
        axis = self.map_fig.yaxis[0]
        if y == "torque_scale":  # a few set values: each one a tick, in per cent, as the static maps
            axis.ticker, axis.major_label_overrides = FixedTicker(ticks=list(ys)), {v: f"{v * 100:g} %" for v in ys}
        else:
            axis.ticker, axis.major_label_overrides = (FixedTicker(ticks=log_ticks(ys)) if log else BasicTicker()), {}
        axis.axis_label = label(y)
        untrusted = int((~panel["_trusted"]).sum())
        self.map_fig.title.text = (f"{self.grid_select.value}: {colour}, gap {facet.value} mm; "
                                   f"{untrusted} of {len(panel)} cells not trusted (hatched)"
                                   + ("" if len(shown) == len(panel) else f"; {len(shown)} shown"))
        self.legend.text = legend_html(panel, colour)

    def show_case(self, attr, old, new):
        """Start the clicked cell's case on a worker thread; ``_show_result`` draws it."""
        from .figures import case_of_row

        ids = self.cells.data["case_id"]
        if not new or not 0 <= new[0] < len(ids):  # nothing, or an index no cell has (-1 is not the last)
            return
        case_id = ids[new[0]]
        row = self.df[self.df["_case_id"].astype(str) == case_id].iloc[0]
        params, settings = case_of_row(row, self.config)
        settings = {k: v for k, v in settings.items() if not k.startswith("_")}
        t_end = float(settings.get("t_end_s", 0.0) or row["t_final_s"])
        self.pending = case_id
        self.case.text = f"running case {case_id} again ({row['grid']}) ..."
        done = _runner().submit(_rerun, params, settings, t_end)
        # The only Document call safe from another thread: the drawing runs on the page's own loop.
        done.add_done_callback(lambda future: self.doc.add_next_tick_callback(
            functools.partial(self._show_result, row, params, future)))

    def _show_result(self, row: pd.Series, params: dict, future) -> None:
        """Draw a case that ran again, unless a later click has asked for another."""
        if row["_case_id"] != self.pending:
            return
        try:
            result, traj = future.result()
        except Exception as exc:  # a case that cannot run again says so on the page; the server serves on
            self.case.text = f"case {row['_case_id']} could not run again: {exc}"
            return
        gap = float(row["gap_m"])
        # The window the map's labels were judged on; the whole run where it never opened.
        t_win = window_start(row) or 0.0
        window = traj[traj["t_s"] >= t_win]
        self.orbit_src.data = dict(x=window["x_m"] * 1e3, y=window["y_m"] * 1e3)
        angle = np.linspace(0.0, 2.0 * math.pi, 200)
        self.circle_src.data = dict(x=gap * 1e3 * np.cos(angle), y=gap * 1e3 * np.sin(angle))
        ratio = traj["psi_dot_rad_s"] / traj["omega_rad_s"].where(traj["omega_rad_s"] != 0.0)
        self.time_src.data = dict(t=traj["t_s"], r=traj["r_m"] * 1e3, fn=traj["fn_n"], ratio=ratio.fillna(0.0))
        freq, amp, _, max_hz, lines = spectrum(traj, t_win, marks=spectrum_marks(row))
        keep = np.abs(freq) <= max_hz
        self.spec_src.data = dict(f=freq[keep], a=amp[keep] * 1e3)
        self.marks_src.data = _spectrum_marks(lines, max_hz, float(amp[keep].max() * 1e3) if keep.any() else 1.0)
        again = "" if result["regime"] == row["regime"] else (
            f"<br><i>run again: {result['regime']} (the map says {row['regime']})</i>")
        self.case.text = _case_summary(row, params) + again


def _spectrum_marks(lines, max_hz: float, top: float) -> dict:
    """The spectrum's marked lines within its range, up to the spectrum's ``top``, each name one
    step lower than a close neighbour's (closer than a tenth of the range) so that names do not sit
    on one another."""
    shown = sorted((f, name) for name, f in lines if np.isfinite(f) and abs(f) <= max_hz)
    heights, last = [], None
    for f, _ in shown:
        step = heights[-1] + 1 if last is not None and f - last < 0.1 * max_hz else 0
        heights.append(step)
        last = f
    return dict(f=[f for f, _ in shown], name=[n for _, n in shown], top=[top] * len(shown),
                label_y=[top * (1 - 0.12 * k) for k in heights], colour=["red" if "X" in n else "green" for _, n in shown])


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def serve(folder, port: int | None = None, stream=None) -> None:
    """Serve the page of ``folder`` on 127.0.0.1 until interrupted, printing its URL."""
    from bokeh.application import Application
    from bokeh.application.handlers.function import FunctionHandler
    from bokeh.server.server import Server

    port = port or free_port()
    server = Server({"/": Application(FunctionHandler(make_document(folder)))}, address="127.0.0.1", port=port,
                    allow_websocket_origin=[f"127.0.0.1:{port}", f"localhost:{port}"])
    server.start()
    print(f"rubmap explore: http://127.0.0.1:{port}/ (this machine only; Ctrl-C stops it)", file=stream or sys.stdout,
          flush=True)
    try:
        server.io_loop.start()
    except KeyboardInterrupt:
        pass
    finally:
        server.stop()

"""``rubmap explore RESULTS``: a map you can click, served on this machine only.

The page shows one sub-grid's map (its regime, or a metric, cell by cell, one gap at a time),
invalid cells hatched and counted.  Clicking a cell runs that case again, from its row's own
parameters and its grid's settings (``engine.figures.case_from_sweep``), in the same compiled
engine, and shows it as the case figure does: the orbit inside the clearance circle, R and F_n
over time, the whirl ratio, the full spectrum with the spin's +-1X, and the row's validity.

The page is a Bokeh server application (Python callbacks, no hand-written JavaScript), bound to
127.0.0.1: it serves the results folder to this machine's browser and nothing else.
"""
from __future__ import annotations

import math
import socket
import sys

import numpy as np
import pandas as pd

from .analysis import trust_text, window_start
from .plots import REGIME_COLOURS, is_signed, label, metric_cmap, metric_norm, spectrum

#: The metrics the page offers to colour by, after the regime.
METRIC_CHOICES = ("win_amp_max_m", "win_contact_fraction", "whirl_ratio", "win_fn_mean_n", "fn_max_n",
                  "slip_ratio", "backward_onset_s", "drive_torque_ratio", "shaft_shear_ratio")
#: Samples of a re-simulated case: enough for the spectrum of a backward rolling whirl at hundreds
#: of Hz, few enough to draw in the browser at once.
CASE_SAMPLES = 40_000


def _cells(df: pd.DataFrame, x: str, y: str, colour: str) -> dict:
    """The map's rectangles: centre, size (on the axes' edges, as the static maps draw them), fill,
    and the row's identity and labels, for the plot's data source."""
    from .plots import _edges

    xs, ys = np.sort(df[x].unique()), np.sort(df[y].unique())
    ex, ey = _edges(xs), _edges(ys)
    ix, iy = np.searchsorted(xs, df[x].to_numpy()), np.searchsorted(ys, df[y].to_numpy())
    if colour == "regime":
        fill = [REGIME_COLOURS.get(str(r), "#ffffff") for r in df["regime"]]
    else:
        fill = _metric_colours(df, colour)
    valid = df["valid"].astype(bool).to_numpy()
    return {"x": 0.5 * (ex[ix] + ex[ix + 1]), "y": 0.5 * (ey[iy] + ey[iy + 1]), "w": ex[ix + 1] - ex[ix],
            "h": ey[iy + 1] - ey[iy], "fill": fill, "hatch": np.where(valid, " ", "/").tolist(),
            "case_id": df["_case_id"].astype(str).tolist(), "regime": df["regime"].astype(str).tolist(),
            "valid": valid.tolist(), "invalid_reason": df["invalid_reason"].astype(str).tolist(),
            "in_range": df["in_model_range"].astype(bool).tolist() if "in_model_range" in df else [True] * len(df),
            "rig_limit": df["rig_limit"].astype(str).tolist() if "rig_limit" in df else ["not_judged"] * len(df),
            "torque_ratio": df["drive_torque_ratio"].to_numpy(dtype=float) if "drive_torque_ratio" in df
            else np.full(len(df), np.nan),
            "mu": df["mu"].to_numpy(dtype=float), "value": df[colour].astype(str).tolist()
            if colour == "regime" else df[colour].to_numpy(dtype=float)}


def _metric_colours(df: pd.DataFrame, metric: str) -> list[str]:
    """Hex colours of a metric over the panel, on the static maps' own scale (``plots.metric_norm``,
    ``plots.metric_cmap``); white where it is not finite."""
    from matplotlib import colormaps
    from matplotlib.colors import to_hex

    norm, cmap = metric_norm(df, metric), colormaps[metric_cmap(metric)]
    return [to_hex(cmap(norm(v))) if np.isfinite(v) else "#ffffff" for v in df[metric].to_numpy(dtype=float)]


def _case_summary(row: pd.Series, params: dict) -> str:
    """The case view's heading: its id, the map's axes and labels, and whether it is valid."""
    shown = ", ".join(f"{name} = {params[name]:g}" for name in ("mu", "gap_m", "speed_hz", "torque_scale")
                      if name in params and isinstance(params[name], float))
    return (f"<b>case {row['_case_id']}</b> ({row['grid']}): {shown}<br>regime <b>{row['regime']}</b>, "
            f"whirl {row['whirl_direction']}, {row['contact_regime']}; <b>{trust_text(row)}</b>")


def map_frame(folder) -> pd.DataFrame:
    """The map's rows the page shows: the folder's listed parts, read as ``rubmap status`` counts
    them (an unlisted or foreign file in the folder is not the map's)."""
    from .io.report import inspect_folder

    return inspect_folder(folder, verify=False).read_cases()


def make_document(folder):
    """The Bokeh application of a results folder: ``doc`` -> the page (``Page``)."""
    df = map_frame(folder)
    return lambda doc: Page(folder, df, doc)


class Page:
    """One open page: its widgets, the map's and the clicked case's data sources and figures."""

    def __init__(self, folder, df: pd.DataFrame, doc):
        from bokeh.layouts import column, row as bokeh_row
        from bokeh.models import ColumnDataSource, Div, Select

        self.folder, self.df = folder, df
        grids = [str(g) for g in df["grid"].astype(str).unique()]
        self.grid_select = Select(title="grid", value=grids[0], options=grids, name="grid")
        self.colour_select = Select(title="colour", value="regime", name="colour",
                                    options=["regime", *[m for m in METRIC_CHOICES if m in df.columns]])
        self.facet_select = Select(title="gap (mm)", name="gap")
        self.cells = ColumnDataSource(name="cells")
        self.note = Div(name="note")
        self.case = Div(name="case", text="click a cell to run its case again", width=900)
        self.orbit_src, self.circle_src = ColumnDataSource(dict(x=[], y=[])), ColumnDataSource(dict(x=[], y=[]))
        self.time_src = ColumnDataSource(dict(t=[], r=[], fn=[], ratio=[]))
        self.spec_src = ColumnDataSource(dict(f=[], a=[]))
        self.marks_src = ColumnDataSource(dict(f=[], name=[], top=[]))
        self.map_fig = self._map_figure()
        self.cells.selected.on_change("indices", self.show_case)
        for widget in (self.grid_select, self.colour_select, self.facet_select):
            widget.on_change("value", lambda attr, old, new: self.refresh())
        case_figures = self._case_figures()
        self.refresh()
        doc.title = f"rubmap explore {folder}"
        orbit_fig, r_fig, fn_fig, ratio_fig, spec_fig = case_figures
        doc.add_root(column(bokeh_row(self.grid_select, self.colour_select, self.facet_select), self.note,
                            bokeh_row(self.map_fig, column(self.case, orbit_fig)),
                            bokeh_row(column(r_fig, fn_fig, ratio_fig), spec_fig)))

    def _map_figure(self):
        from bokeh.models import HoverTool, TapTool
        from bokeh.plotting import figure

        map_fig = figure(name="map", width=620, height=480, x_axis_label=label("mu"), tools="tap,reset,save")
        map_fig.rect("x", "y", "w", "h", source=self.cells, fill_color="fill", line_color="white", hatch_pattern="hatch",
                     hatch_color="black", hatch_alpha=0.6, name="cell_glyphs", nonselection_fill_alpha=0.55,
                     selection_line_color="black", selection_line_width=2)
        map_fig.add_tools(HoverTool(tooltips=[("mu", "@mu"), ("regime", "@regime"), ("value", "@value"),
                                              ("valid", "@valid"), ("why not", "@invalid_reason"),
                                              ("in the model's range", "@in_range"), ("rig limit", "@rig_limit"),
                                              ("drive torque / motor", "@torque_ratio")]))
        map_fig.select_one(TapTool).mode = "replace"
        return map_fig

    def _case_figures(self):
        """The clicked case's orbit, R, F_n, whirl ratio and spectrum."""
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
        spec_fig = figure(title="full spectrum of x + iy (< 0 backward); ±1X dashed", width=560, height=220,
                          x_axis_label="frequency (Hz)", y_axis_label="amplitude (mm)", name="spectrum")
        spec_fig.line("f", "a", source=self.spec_src, line_width=0.7)
        spec_fig.segment(x0="f", x1="f", y0=0, y1="top", source=self.marks_src, line_dash="dashed", color="red")
        return orbit_fig, r_fig, fn_fig, ratio_fig, spec_fig

    def grid_frame(self):
        df = self.df
        part = df[df["grid"].astype(str) == self.grid_select.value]
        y = "torque_scale" if (part["drive"].astype(str) == "motor").all() else "speed_hz"
        return part, y

    def refresh(self):
        """Draw the chosen grid, colour and gap."""
        part, y = self.grid_frame()
        gaps = sorted(part["gap_m"].dropna().unique())
        options = [f"{g * 1e3:g}" for g in gaps]
        facet, colour = self.facet_select, self.colour_select.value
        if facet.value not in options:
            facet.options, facet.value = options, options[0]
        panel = part[np.isclose(part["gap_m"] * 1e3, float(facet.value))]
        self.cells.data = _cells(panel, "mu", y, colour)
        n_invalid = int((~panel["valid"].astype(bool)).sum())
        self.map_fig.yaxis.axis_label = label(y)
        self.map_fig.title.text = (f"{self.grid_select.value}: {colour}, gap {facet.value} mm; "
                                   f"{n_invalid} of {len(panel)} cells invalid (hatched)")
        self.note.text = "" if colour == "regime" else (
            f"{colour}: colour from {np.nanmin(panel[colour]):.4g} to {np.nanmax(panel[colour]):.4g}"
            + (", diverging about 0" if is_signed(colour) else ""))

    def show_case(self, attr, old, new):
        """Run the clicked cell's case again and draw it."""
        from .api import simulate
        from .figures import case_from_sweep

        ids = self.cells.data["case_id"]
        if not new or not 0 <= new[0] < len(ids):  # nothing, or an index no cell has (-1 is not the last)
            return
        df = self.df
        case_id = ids[new[0]]
        row = df[df["_case_id"].astype(str) == case_id].iloc[0]
        params, settings = case_from_sweep(self.folder, case_id)
        settings = {k: v for k, v in settings.items() if not k.startswith("_")}
        t_end = float(settings.get("t_end_s", 0.0) or row["t_final_s"])
        result, traj = simulate(record=t_end / CASE_SAMPLES, **params, **settings)
        gap = float(row["gap_m"])
        # The window the map's labels were judged on; the whole run where it never opened.
        t_win = window_start(row) or 0.0
        window = traj[traj["t_s"] >= t_win]
        self.orbit_src.data = dict(x=window["x_m"] * 1e3, y=window["y_m"] * 1e3)
        angle = np.linspace(0.0, 2.0 * math.pi, 200)
        self.circle_src.data = dict(x=gap * 1e3 * np.cos(angle), y=gap * 1e3 * np.sin(angle))
        ratio = traj["psi_dot_rad_s"] / traj["omega_rad_s"].where(traj["omega_rad_s"] != 0.0)
        self.time_src.data = dict(t=traj["t_s"], r=traj["r_m"] * 1e3, fn=traj["fn_n"], ratio=ratio.fillna(0.0))
        freq, amp, _, max_hz, lines = spectrum(traj, t_win)
        keep = np.abs(freq) <= max_hz
        self.spec_src.data = dict(f=freq[keep], a=amp[keep] * 1e3)
        shown = [(n, f) for n, f in lines if np.isfinite(f) and abs(f) <= max_hz]
        top = float(amp[keep].max() * 1e3) if keep.any() else 1.0
        self.marks_src.data = dict(f=[f for _, f in shown], name=[n for n, _ in shown], top=[top] * len(shown))
        again = "" if result["regime"] == row["regime"] else (
            f"<br><i>run again: {result['regime']} (the map says {row['regime']})</i>")
        self.case.text = _case_summary(row, params) + again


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

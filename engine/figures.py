"""The standard figure set of a sweep, and the single-case figure: the edge between the
Parquet maps, the simulator and ``engine.plots``.

``engine.plots`` draws; this module decides what to draw, runs the few simulations a figure
needs (the run-up curves), and writes the files.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from . import plots
from .analysis import cell_survival, kaplan_meier, onset_probability, paired_cells
from .api import simulate
from .io.config import parse_config
from .io.folder import write_outputs
from .io.ledger import read_manifest
from .io.report import read_map

METRICS_TO_MAP = ("win_amp_max_m", "win_contact_fraction", "whirl_ratio", "fn_max_n", "drive_torque_ratio",
                  "shaft_shear_ratio")
#: Deviations from the closed forms (docs/closed_forms.md), mapped where a grid has any.
DEVIATIONS_TO_MAP = ("dev_roll_whirl_ratio", "dev_roll_fn", "dev_free_amp")


#: The file formats a figure can be written in (``plot --format``).
FORMATS = ("png", "svg", "pdf")


def save_figure(fig, path: Path, formats=("png",), dpi: int = 130) -> list[Path]:
    """Write ``fig`` as ``path`` in each of ``formats`` (``FORMATS``: .png, .svg, .pdf), close it,
    and return the files written.

    The figure is drawn in memory and written by ``engine.io.folder.write_outputs``, so a
    ``_figures`` folder or a figure file that someone replaced by a link is refused, never
    written through.
    """
    import io

    import matplotlib.pyplot as plt

    files = {}
    for kind in formats:
        buffer = io.BytesIO()
        fig.savefig(buffer, format=kind, dpi=dpi)
        files[Path(path).with_suffix("." + kind).name] = buffer.getvalue()
    plt.close(fig)
    return write_outputs(Path(path).parent, files)


def _map_axes(grid_df: pd.DataFrame, drive: str) -> tuple[str, str, str | None]:
    """(x, y, facet) for a grid: mu across, speed or torque up, faceted by the gap when it varies."""
    varying = [c for c in ("mu", "speed_hz", "torque_scale", "gap_m") if grid_df[c].nunique() > 1]
    y = "torque_scale" if drive == "motor" else "speed_hz"
    x = "mu"
    if x not in varying or y not in varying:
        pair = [c for c in varying if c != "gap_m"] + (["gap_m"] if "gap_m" in varying else [])
        if len(pair) < 2:
            return "", "", None
        x, y = pair[0], pair[1]
    facet = "gap_m" if "gap_m" in varying and "gap_m" not in (x, y) else None
    return x, y, facet


def _map_groups(df: pd.DataFrame):
    """((grid, initial state or ""), rows) for every map to draw: one per grid, and one per
    initial state where a grid starts from several (a map has one case per point, so an
    ensemble's maps show replica 0, the case as configured)."""
    df = df[df["replica"] == 0]
    for grid_name, grid_df in df.groupby("grid", observed=True):
        if grid_df["initial"].nunique() > 1:
            for start, part in grid_df.groupby("initial", observed=True):
                yield (str(grid_name), str(start)), part
        else:
            yield (str(grid_name), ""), grid_df


def standard_figures(sweep_dir, formats=("png",), runup_mu: float | None = None,
                     valid_only: bool = False, out=None) -> list[Path]:
    """Regime and metric maps of every grid, and run-up curves, under ``out`` (default
    ``<sweep>/_figures/``).

    Every map hatches the cells that cannot be trusted, each reason its own hatch
    (``plots.UNTRUSTED_HATCHES``); with ``valid_only`` the metric maps also leave the invalid ones blank."""
    sweep_dir = Path(sweep_dir)
    df = read_map(sweep_dir)
    out = Path(out) if out is not None else sweep_dir / "_figures"
    if "branch" in df.columns:  # a hysteresis run: both branches side by side
        return hysteresis_figures(df, out, sweep_dir.name, formats)
    written: list[Path] = []
    for (grid_name, start), grid_df in _map_groups(df):
        drive = str(grid_df["drive"].iloc[0])
        x, y, facet = _map_axes(grid_df, drive)
        if not x:
            continue
        others = [c for c in ("mu", "speed_hz", "torque_scale", "gap_m") if c not in (x, y, facet)]
        for c in others:  # any further axis: keep its first value, and say so in the title
            if grid_df[c].nunique() > 1:
                grid_df = grid_df[grid_df[c] == grid_df[c].min()]
        stem = f"{grid_name}_{start}" if start else grid_name
        about = [drive] if drive != grid_name else []  # a grid named for its drive says it once
        about += [f"from {start}"] if start else []
        label = grid_name + (f" ({', '.join(about)})" if about else "")
        if facet:
            fig = plots.faceted(plots.regime_map, grid_df, x, y, facet)
        else:
            fig = plots.regime_map(grid_df, x, y)
        fig.suptitle(f"{sweep_dir.name}: {label} regimes")
        written += save_figure(fig, out / f"{stem}_regimes", formats)
        deviations = tuple(d for d in DEVIATIONS_TO_MAP if d in grid_df.columns and grid_df[d].notna().any())
        mapped = tuple(m for m in METRICS_TO_MAP if m in grid_df.columns and np.isfinite(grid_df[m]).any())
        for metric in mapped + deviations:
            if facet:
                fig = plots.faceted(plots.metric_map, grid_df, x, y, facet, metric=metric, valid_only=valid_only)
            else:
                fig = plots.metric_map(grid_df, x, y, metric, valid_only=valid_only)
            fig.suptitle(f"{sweep_dir.name}: {label} {metric}")
            # Its own name: a figure without the invalid cells' colours does not replace the one with them.
            written += save_figure(fig, out / f"{stem}_{metric}{'_valid_only' if valid_only else ''}", formats)
    if df["replica"].nunique() > 1:
        written += ensemble_figures(df, out, sweep_dir.name, formats)
    runups = df[df["drive"] == "motor"]
    if len(runups):
        scales = sorted(runups["torque_scale"].unique())
        fig = runup_figure(scales, title=f"{sweep_dir.name}: run-ups without the ring",
                           gaps_m=sorted(runups["gap_m"].dropna().unique()))
        written += save_figure(fig, out / "runup_curves", formats)
    return written


def comparison_figures(sweep_dir, other_dir, formats=("png",), out=None) -> list[Path]:
    """``plot SWEEP --compare OTHER``: for every grid, where the regimes of OTHER and SWEEP
    differ, in ``<sweep>/_figures/compare_<other>_<grid>``."""
    sweep_dir, other_dir = Path(sweep_dir), Path(other_dir)
    pairs = paired_cells(read_map(other_dir), read_map(sweep_dir))
    written: list[Path] = []
    for grid_name, grid_pairs in pairs.groupby("grid"):
        drive = "motor" if grid_pairs["torque_scale"].nunique() > 1 else "constant_speed"
        x, y, facet = _map_axes(grid_pairs.rename(columns={"regime_b": "regime"}), drive)
        if not x:
            continue
        names = (other_dir.name, sweep_dir.name)
        changed = grid_pairs[grid_pairs["regime_a"] != grid_pairs["regime_b"]]
        shown = sorted(set(changed["regime_a"]) | set(changed["regime_b"]))
        if facet:
            fig = plots.faceted(plots.difference_map, grid_pairs, x, y, facet, names=names, legend_regimes=shown)
        else:
            fig = plots.difference_map(grid_pairs, x, y, names=names, legend_regimes=shown)
        fig.suptitle(f"{grid_name}: regimes of {sweep_dir.name} where they differ from {other_dir.name} "
                     f"({len(changed)} of {len(grid_pairs)} cells)")
        written += save_figure(fig, (Path(out) if out is not None else sweep_dir / "_figures")
                               / f"compare_{other_dir.name}_{grid_name}", formats)
    return written


def ensemble_figures(df: pd.DataFrame, out: Path, name: str, formats, n_cells: int = 4) -> list[Path]:
    """For each grid of an ensemble: the map of the probability of backward whirl by t_end with
    its 10/50/90 % contours, and survival curves of the ``n_cells`` cells nearest 50 %."""
    written = []
    for grid_name, grid_df in df.groupby("grid", observed=True):
        one = grid_df[grid_df["replica"] == 0]
        x, y, facet = _map_axes(one, str(one["drive"].iloc[0]))
        if not x:
            continue
        by = [c for c in (x, y, facet) if c]
        others = [c for c in ("mu", "speed_hz", "torque_scale", "gap_m") if c not in by and grid_df[c].nunique() > 1]
        part = grid_df
        for c in others:
            part = part[part[c] == part[c].min()]
        t_s = float(part.loc[part["_status"].astype(str) == "ok", "t_final_s"].max())
        cells = onset_probability(part, by, t_s)
        if facet:
            fig = plots.faceted(plots.probability_map, cells, x, y, facet)
        else:
            fig = plots.probability_map(cells, x, y)
        one_draw = int(cells["one_draw"].sum())
        fig.suptitle(f"{name}/{grid_name}: P(backward by {t_s:g} s), Kaplan-Meier over {int(cells['n_replicas'].max())} "
                     f"replicas" + (f"; {one_draw} cell(s) one draw (all onsets alike)" if one_draw else ""),
                     fontsize=10)
        written += save_figure(fig, out / f"{grid_name}_p_backward", formats)
        uncertain = cells.iloc[(cells["p_backward"] - 0.5).abs().argsort()[:n_cells]]
        keys = uncertain[by].to_dict("records")
        curves = []
        for key in keys:
            mask = np.logical_and.reduce([part[c] == v for c, v in key.items()]) & (part["_status"].astype(str) == "ok")
            label = ", ".join(plots.named_value(c, v) for c, v in key.items())
            curves.append(kaplan_meier(*cell_survival(part[mask])).assign(cell=label))
        fig = plots.survival_curves(pd.concat(curves, ignore_index=True), t_s,
                                    title=f"{name}/{grid_name}: the {len(keys)} cells nearest 50 %")
        written += save_figure(fig, out / f"{grid_name}_survival", formats)
    return written


def hysteresis_figures(df: pd.DataFrame, out: Path, name: str, formats) -> list[Path]:
    """Regime maps of the up and the down branch of a hysteresis run, speed across, one row per
    other varying parameter value (for example mu), one figure per gap."""
    import matplotlib.pyplot as plt

    others = [c for c in ("mu", "gap_m", "torque_scale") if df[c].nunique() > 1]
    y = others[0] if others else "mu"
    written = []
    groups = df.groupby("gap_m") if "gap_m" in others and y != "gap_m" else [(None, df)]
    for gap, part in groups:
        fig, axes = plt.subplots(1, 2, figsize=(12, 4.2), layout="constrained", sharey=True)
        for ax, branch in zip(axes, ("up", "down")):
            one = part[part["branch"] == branch]
            plots.regime_map(one, "speed_hz", y, ax=ax, legend=False,
                             title=f"{branch}: speed stepped {'up' if branch == 'up' else 'down'}")
        plots.regime_legend(axes[-1], part)
        suffix = f"_gap{gap * 1e3:g}mm" if gap is not None else ""
        fig.suptitle(f"{name}: hysteresis" + (f", gap {gap * 1e3:g} mm" if gap is not None else ""))
        written += save_figure(fig, out / f"hysteresis_regimes{suffix}", formats)
    return written


def runup_curves_data(scales, record_dt: float = 2e-3, **params) -> tuple[pd.DataFrame, pd.DataFrame, float]:
    """Run-ups without the ring at each torque scale: (curves, peaks, omega_c_hz)."""
    curves, peaks = [], []
    omega_c = None
    for scale in scales:
        t_end = 6.0 if scale >= 0.5 else 20.0 if scale >= 0.05 else 60.0
        row, traj = simulate(drive="motor", ring=0, torque_scale=scale, t_end_s=t_end, record=record_dt, **params)
        omega_c = row["omega_c_hz"]
        curves.append(pd.DataFrame({"torque_scale": scale, "speed_hz": traj["omega_rad_s"] / (2 * 3.141592653589793),
                                    "r_m": traj["r_m"]}))
        peaks.append({"torque_scale": scale, "peak_speed_hz": row["peak_speed_hz"], "peak_amp_m": row["peak_amp_m"],
                      "peak_speed_ratio": row["peak_speed_ratio"]})
    return pd.concat(curves, ignore_index=True), pd.DataFrame(peaks), omega_c


def runup_figure(scales, title: str = "", gaps_m=(), **params):
    curves, peaks, omega_c = runup_curves_data(scales, **params)
    fig = plots.runup_curves(curves, omega_c, peaks=peaks, gaps_m=gaps_m)
    fig.axes[0].set_xlim(0, max(6.0, 1.3 * peaks["peak_speed_ratio"].max()))
    if title:
        fig.axes[0].set_title(title, fontsize=10)
    return fig


def case_from_sweep(sweep_dir, case_id: str) -> tuple[dict, dict]:
    """(parameters, settings) of one case of a sweep, to run it again in detail.

    Only the folder's listed parts are read, as ``rubmap status`` counts them.

    Raises
    ------
    KeyError
        If no case has that id (a prefix of at least 6 characters is enough), or the folder holds no map.
    FolderError
        If the folder is not one this engine wrote.
    """
    from .io.report import inspect_folder
    from .model.params import NAMES

    if len(case_id) < 6:
        raise KeyError(f"give at least 6 characters of the case id, got {case_id!r}")
    report = inspect_folder(sweep_dir, verify=False)
    if report.manifest.get("kind") != "sweep" or not report.case_files:
        what = f"a {report.manifest.get('kind')} run" if report.manifest.get("kind") != "sweep" else "no cases yet"
        raise KeyError(f"{sweep_dir} holds {what}, not a map's cases to rerun (a folder `rubmap sweep CONFIG` wrote)")
    frame = report.read_cases(columns=["_case_id", "grid", *NAMES])
    hits = frame[frame["_case_id"].str.startswith(case_id)]
    if len(hits) != 1:
        raise KeyError(f"{len(hits)} cases of {sweep_dir} have an id starting with {case_id!r}")
    return case_of_row(hits.iloc[0], sweep_config(sweep_dir))


def sweep_config(sweep_dir):
    """The parsed config a sweep folder's manifest holds: what its cases were run with."""
    manifest = read_manifest(Path(sweep_dir))
    return parse_config(manifest["config_text"], manifest.get("config_path", "<manifest>"))


def case_of_row(row, config) -> tuple[dict, dict]:
    """(parameters, settings) of the case a map's row is, under its sweep's ``config``
    (``sweep_config``): its parameters from the row, its grid's solver settings."""
    from .cases import ignored_parameters, resolve_params
    from .integrator.settings import SETTING_DEFAULTS, SETTING_NAMES
    from .model.params import ENUMS, NAMES

    # A parameter the case never reads is missing in its row; the rest are the case's own values.
    params = {name: (str(row[name]) if name in ENUMS else float(row[name])) for name in NAMES if pd.notna(row[name])}
    ignored = ignored_parameters(resolve_params(params))
    params = {name: value for name, value in params.items() if name not in ignored}
    grid = next(g for g in config.grids if g.name == str(row["grid"]))
    settings = {k: grid.solver[k] for k in SETTING_NAMES if grid.solver[k] != SETTING_DEFAULTS[k]}  # as the grid set
    return params, {**settings, "_case_id": row["_case_id"], "_classify": config.classify}


def write_case_figure(row: dict, traj: pd.DataFrame, gap_m: float, path: Path, formats=("png",)) -> list[Path]:
    fig = plots.case_figure(traj, row, gap_m)
    return save_figure(fig, path, formats)

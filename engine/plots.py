"""Figures from maps and single cases.  Each function takes a DataFrame (and an Axes where it
draws one panel) and returns the Figure; none computes physics.

Colours: one fixed colour per regime, so every map reads the same; failed and diverged
cases are drawn in black and dark red with a cross, never hidden; cells that are not
``valid`` are hatched.
"""
from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")  # files only: no display is needed or assumed
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Circle, Patch, Rectangle  # noqa: E402

from .analysis import trust_text, window_start  # noqa: E402

REGIME_COLOURS = {
    "no_contact": "#d9d9d9",
    "impacting": "#fdb863",
    "forward_rub": "#1b9e77",
    "backward_rolling": "#2166ac",
    "backward_slipping": "#92c5de",
    "diverged": "#67001f",
    "failed": "#000000",
}
FAILED_REGIMES = ("diverged", "failed")
WHIRL_COLOURS = {"forward": "#1b9e77", "backward": "#2166ac", "none": "#d9d9d9",
                 "diverged": REGIME_COLOURS["diverged"], "failed": REGIME_COLOURS["failed"]}
CONTACT_COLOURS = {"no_contact": "#d9d9d9", "impacting": "#fdb863", "full_rub": "#b35806",
                   "diverged": REGIME_COLOURS["diverged"], "failed": REGIME_COLOURS["failed"]}
#: The label column, and its colours, that shows each boundary predicate's own quantity.
PREDICATE_MAPS = {"backward": ("whirl_direction", WHIRL_COLOURS), "contact": ("contact_regime", CONTACT_COLOURS),
                  "regime": ("regime", REGIME_COLOURS)}
DIRECTION_MARKERS = {"forward": "^", "backward": "v"}
INVALID_HATCH = "////"

# Units from the column-name suffixes, for axis labels and colour bars.
_SUFFIX_UNITS = (("_rad_s", "rad/s"), ("_hz", "Hz"), ("_mm", "mm"), ("_m", "m"), ("_n", "N"), ("_nm", "N m"),
                 ("_j", "J"), ("_s", "s"))


#: Axis labels in the notation of the physics notes, where the column name is not it.
_LABELS = {"mu": "friction coefficient μ", "speed_hz": "spin speed Ω (Hz)", "gap_m": "radial gap δ (m)",
           "torque_scale": "motor-torque scale s (%)", "whirl_ratio": "whirl ratio ψ'/Ω"}


def label(column: str) -> str:
    """'gap_m' -> 'radial gap δ (m)', 'win_fn_mean_n' -> 'win fn mean (N)'."""
    if column in _LABELS:
        return _LABELS[column]
    for suffix, unit in _SUFFIX_UNITS:
        if column.endswith(suffix):
            return f"{column[: -len(suffix)].replace('_', ' ')} ({unit})"
    return column.replace("_", " ")


def _new_axes(ax):
    if ax is None:
        fig, ax = plt.subplots(figsize=(6.4, 4.8), layout="constrained")
    return ax.figure, ax


def _grid_image(df, x, y, values):
    """Values on the (x, y) lattice of the map, as an image with cell edges."""
    xs = np.sort(df[x].unique())
    ys = np.sort(df[y].unique())
    image = np.full((len(ys), len(xs)), np.nan)
    ix = np.searchsorted(xs, df[x].to_numpy())
    iy = np.searchsorted(ys, df[y].to_numpy())
    image[iy, ix] = values
    return xs, ys, image


def _edges(v):
    v = np.asarray(v, dtype=float)
    if len(v) == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5]) if v[0] == 0 else np.array([v[0] * 0.9, v[0] * 1.1])
    if np.all(v > 0) and v[-1] / v[0] > 5:  # log-spaced axes get geometric edges
        mid = np.sqrt(v[1:] * v[:-1])
        return np.concatenate([[v[0] ** 2 / mid[0]], mid, [v[-1] ** 2 / mid[-1]]])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def _set_scale(ax, x, y, xs, ys):
    """Log axes for values spread over more than a factor 5, with plain-number ticks at 1-2-5
    steps (a log axis's own ticks are its decades alone, 10^0 and 10^1, which cannot be read
    2.29 Hz off)."""
    from matplotlib.ticker import FixedFormatter, FixedLocator, NullFormatter, ScalarFormatter

    for values, setter, axis in ((xs, ax.set_xscale, ax.xaxis), (ys, ax.set_yscale, ax.yaxis)):
        if len(values) > 1 and np.all(values > 0) and values[-1] / values[0] > 5:
            setter("log")
            lo, hi = np.floor(np.log10(values[0])), np.ceil(np.log10(values[-1]))
            ticks = [m * 10.0 ** e for e in np.arange(lo, hi + 1) for m in (1, 2, 5)]
            axis.set_major_locator(FixedLocator([t for t in ticks if values[0] * 0.8 <= t <= values[-1] * 1.25]))
            axis.set_major_formatter(ScalarFormatter())
            axis.set_minor_formatter(NullFormatter())
    for column, values, axis in ((x, xs, ax.xaxis), (y, ys, ax.yaxis)):
        if column == "torque_scale":  # a few set values: each one a tick, in per cent
            axis.set_major_locator(FixedLocator(list(values)))
            axis.set_major_formatter(FixedFormatter([f"{v * 100:g} %" for v in values]))
            axis.set_minor_formatter(NullFormatter())
    ax.set_xlabel(label(x))
    ax.set_ylabel(label(y))


def _check_single_valued(df, x, y):
    dup = df.duplicated([x, y])
    if dup.any():
        raise ValueError(
            f"the map has several cases per ({x}, {y}) point: fix or facet the other axes first "
            f"(for example df[df.gap_m == 0.0009])"
        )


def category_map(df, x: str, y: str, column: str, colours: dict, ax=None, legend: bool = True,
                 title: str | None = None, extra_handles=()):
    """One colour per value of a label column over two axes.

    Failed and diverged cases are crossed, and cells whose ``valid`` is false (outside the
    contact model's validity, or failed: see ``invalid_reason``) are hatched, with a legend
    entry, so no cell that cannot be trusted looks like one that can.

    Parameters
    ----------
    df : DataFrame
        One case per (x, y) point: filter or facet the other axes first.
    x, y : str
        Columns for the two axes (``"mu"``, ``"speed_hz"``, ``"gap_m"`` ...).
    column : str
        The label column (``"regime"``, ``"whirl_direction"``, ``"contact_regime"``).
    colours : dict
        Label -> colour, in legend order.
    """
    _check_single_valued(df, x, y)
    fig, ax = _new_axes(ax)
    names = list(colours)
    codes = df[column].astype(str).map({n: i for i, n in enumerate(names)}).to_numpy(dtype=float)
    xs, ys, image = _grid_image(df, x, y, codes)
    cmap = ListedColormap(list(colours.values()))
    ax.pcolormesh(_edges(xs), _edges(ys), np.ma.masked_invalid(image), cmap=cmap, vmin=-0.5,
                  vmax=len(names) - 0.5, shading="flat")
    bad = df[df[column].astype(str).isin(FAILED_REGIMES)]
    if len(bad):
        ax.scatter(bad[x], bad[y], marker="x", color="white", s=25, linewidths=1.2, zorder=3)
    n_invalid = _hatch_invalid(ax, df, x, y, xs, ys)
    _set_scale(ax, x, y, xs, ys)
    mark_critical_speed(ax, df, x, y)
    if title:
        ax.set_title(title, fontsize=10)
    if legend:
        handles = list(extra_handles) + ([invalid_handle()] if n_invalid else [])
        category_legend(ax, df[column], colours, handles)
    return fig


def _hatch_invalid(ax, df, x, y, xs, ys) -> int:
    """Hatch every cell whose ``valid`` is false; return how many."""
    if "valid" not in df.columns:
        return 0
    invalid = df[~df["valid"].astype(bool)]
    ex, ey = _edges(xs), _edges(ys)
    for xv, yv in zip(invalid[x], invalid[y]):
        i, j = np.searchsorted(xs, xv), np.searchsorted(ys, yv)
        ax.add_patch(Rectangle((ex[i], ey[j]), ex[i + 1] - ex[i], ey[j + 1] - ey[j], fill=False, hatch=INVALID_HATCH,
                               edgecolor="0.15", linewidth=0, zorder=2))
    return len(invalid)


def invalid_handle():
    """The legend entry of hatched cells (a new artist for each legend)."""
    return Patch(facecolor="white", edgecolor="0.15", hatch=INVALID_HATCH, label="invalid (see invalid_reason)")


def regime_map(df, x: str, y: str, ax=None, legend: bool = True, title: str | None = None):
    """Regimes over two axes, one colour each (``category_map``); an impacting cell also
    shows its whirl direction, a triangle up (forward) or down (backward)."""
    fig = category_map(df, x, y, "regime", REGIME_COLOURS, ax, legend=False, title=title)
    ax = ax or fig.axes[0]
    handles = []
    if "whirl_direction" in df.columns:
        impacting = df[df["regime"].astype(str) == "impacting"]
        for direction, marker in DIRECTION_MARKERS.items():
            part = impacting[impacting["whirl_direction"].astype(str) == direction]
            if len(part):
                ax.scatter(part[x], part[y], marker=marker, s=16, color="0.15", linewidths=0, zorder=3)
                handles.append(Line2D([], [], marker=marker, ls="", color="0.15", label=f"impacting, {direction} whirl"))
    if legend:
        if "valid" in df.columns and not df["valid"].astype(bool).all():
            handles.append(invalid_handle())
        category_legend(ax, df["regime"], REGIME_COLOURS, handles)
    return fig


#: The colour of a cell that has the same regime in both maps of a comparison.
SAME_COLOUR = "#ffffff"


def difference_map(pairs, x: str, y: str, ax=None, legend: bool = True, title: str | None = None,
                   names=("a", "b"), legend_regimes=None):
    """Where two maps of the same grid differ: a cell whose regime is the same in both is white;
    one that differs takes the colour of its regime in the second map (``regime_b``) and is
    outlined, with the first map's regime drawn as a small square of its colour in the corner.
    A cell invalid in either map is hatched.

    Parameters
    ----------
    pairs : DataFrame
        One row per cell: ``x``, ``y``, ``regime_a``, ``regime_b``, ``valid`` (both valid).
    names : (str, str)
        The two maps' names, for the legend.
    legend_regimes : sequence of str, optional
        The regimes the legend lists (default: those of this panel's differing cells), so that
        the one legend of a faceted figure covers every panel.
    """
    _check_single_valued(pairs, x, y)
    fig, ax = _new_axes(ax)
    a, b = pairs["regime_a"].astype(str), pairs["regime_b"].astype(str)
    differ = (a != b).to_numpy()
    names_b = list(REGIME_COLOURS)
    codes = np.where(differ, b.map({n: i for i, n in enumerate(names_b)}).to_numpy(dtype=float), len(names_b))
    xs, ys, image = _grid_image(pairs, x, y, codes)
    cmap = ListedColormap(list(REGIME_COLOURS.values()) + [SAME_COLOUR])
    ax.pcolormesh(_edges(xs), _edges(ys), np.ma.masked_invalid(image), cmap=cmap, vmin=-0.5,
                  vmax=len(names_b) + 0.5, shading="flat", edgecolors="face")
    changed = pairs[differ]
    if len(changed):
        ax.scatter(changed[x], changed[y], marker="s", s=9, c=[REGIME_COLOURS[r] for r in a[differ]],
                   edgecolors="0.1", linewidths=0.4, zorder=3)
    n_invalid = _hatch_invalid(ax, pairs, x, y, xs, ys)
    _set_scale(ax, x, y, xs, ys)
    ax.set_title((title + ": " if title else "") + f"{int(differ.sum())} of {len(pairs)} cells differ", fontsize=10)
    if legend:
        extra = [Patch(facecolor=SAME_COLOUR, edgecolor="0.4", label="same regime in both"),
                 Line2D([], [], marker="s", ls="", color="0.5", markeredgecolor="0.1",
                        label=f"small square: the regime in {names[0]}")]
        if n_invalid:
            extra.append(Patch(facecolor="white", edgecolor="0.15", hatch=INVALID_HATCH,
                               label="invalid in either map"))
        shown = list(legend_regimes) if legend_regimes is not None else list(b[differ]) + list(a[differ])
        category_legend(ax, shown, REGIME_COLOURS, extra)
        ax.get_legend().set_title(f"regime in {names[1]} (cell) and {names[0]} (square)", prop={"size": 7})
    return fig


def category_legend(ax, values, colours: dict, extra_handles=()) -> None:
    """A legend of the labels that occur in ``values``, in the fixed order, right of ``ax``."""
    present = set(map(str, values))
    handles = [Patch(facecolor=c, edgecolor="0.4", label=n.replace("_", " "))
               for n, c in colours.items() if n in present]
    ax.legend(handles=handles + list(extra_handles), fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0),
              frameon=False)


def regime_legend(ax, regimes) -> None:
    """The regime legend (for panels drawn with ``legend=False``)."""
    category_legend(ax, regimes, REGIME_COLOURS)


#: Metrics whose sign means something (backward < 0 < forward, below < 0 < above a closed form):
#: drawn on a diverging scale centred at 0.
SIGNED_METRICS = ("whirl_ratio", "whirl_freq_hz", "whirl_speed_rad_s")


def is_signed(metric: str) -> bool:
    return metric in SIGNED_METRICS or metric.startswith("dev_")


def metric_cmap(metric: str) -> str:
    """The colour map of a metric: diverging for a signed one (``is_signed``), viridis otherwise."""
    return "RdBu_r" if is_signed(metric) else "viridis"


def metric_label(metric: str) -> str:
    """A colour bar's label: the metric and its unit, and for a ``dev_*`` column what it is, a
    relative deviation from its closed form (``engine.metrics.predict``)."""
    if metric.startswith("dev_"):
        return f"{metric}: relative deviation from the closed form (0: as predicted)"
    return label(metric)


def metric_norm(df, metric: str, valid_only: bool = False):
    """One colour scale for every panel of a figure: from the finite values of the whole frame
    (its valid cells only, with ``valid_only``), symmetric about 0 for a signed metric."""
    from matplotlib.colors import Normalize, TwoSlopeNorm

    values = df[metric].to_numpy(dtype=float)
    if valid_only and "valid" in df.columns:
        values = values[df["valid"].astype(bool).to_numpy()]
    values = values[np.isfinite(values)]
    if not len(values):
        return Normalize()
    lo, hi = float(values.min()), float(values.max())
    if is_signed(metric):
        # Each side its own slope: a forward whirl ratio of +1 beside backward ones of -55 is still red.
        reach = max(abs(lo), abs(hi)) or 1.0
        return TwoSlopeNorm(vcenter=0.0, vmin=min(lo, -1e-3 * reach), vmax=max(hi, 1e-3 * reach))
    return Normalize(vmin=lo, vmax=hi if hi > lo else lo + (abs(lo) or 1.0))


def metric_map(df, x: str, y: str, metric: str, ax=None, title: str | None = None, cmap: str | None = None,
               valid_only: bool = False, norm=None, colorbar: bool = True):
    """A metric column as continuous colour over two axes, with a colour bar in its unit.

    Cells whose ``valid`` is false are hatched and counted in the colour bar's label;
    ``valid_only`` also leaves their colour blank, so that a colour scale is not set by values
    the contact model cannot vouch for.  ``norm`` (default ``metric_norm`` of ``df``) is the colour
    scale: ``faceted`` gives every panel the figure's one.  A signed metric (``is_signed``) takes a
    diverging map centred at 0.
    """
    _check_single_valued(df, x, y)
    fig, ax = _new_axes(ax)
    values = df[metric].to_numpy(dtype=float)
    hidden = valid_only and "valid" in df.columns
    if hidden:
        values = np.where(df["valid"].astype(bool).to_numpy(), values, np.nan)
    xs, ys, image = _grid_image(df, x, y, values)
    cmap = cmap or metric_cmap(metric)
    norm = norm or metric_norm(df, metric, valid_only)
    mesh = ax.pcolormesh(_edges(xs), _edges(ys), np.ma.masked_invalid(image), cmap=cmap, norm=norm, shading="flat")
    n_invalid = _hatch_invalid(ax, df, x, y, xs, ys)
    if colorbar:
        fig.colorbar(mesh, ax=ax, label=metric_label(metric) + _invalid_note(hidden, n_invalid))
    _set_scale(ax, x, y, xs, ys)
    mark_critical_speed(ax, df, x, y)
    if title:
        ax.set_title(title, fontsize=10)
    return fig


def _invalid_note(hidden: bool, n_invalid: int) -> str:
    """What a metric's colour bar says of the invalid cells: left blank, and how many are hatched."""
    return (" (valid cells only)" if hidden else "") + (f"; {n_invalid} invalid, hatched" if n_invalid else "")


def mark_critical_speed(ax, df, x: str, y: str) -> None:
    """A dashed line at the model's critical speed (``omega_c_hz``) on a spin-speed axis."""
    if "omega_c_hz" not in df.columns or not len(df):
        return
    omega_c = float(np.nanmedian(df["omega_c_hz"].to_numpy(dtype=float)))
    for axis, line in ((x, ax.axvline), (y, ax.axhline)):
        if axis == "speed_hz" and np.isfinite(omega_c):
            line(omega_c, color="k", ls="--", lw=0.8, zorder=4)
            ax.annotate(f"ω_c {omega_c:.2f} Hz", xy=(1.0, omega_c) if axis == y else (omega_c, 1.0),
                        xycoords=("axes fraction", "data") if axis == y else ("data", "axes fraction"),
                        fontsize=6, ha="right" if axis == y else "left", va="bottom")


def probability_map(cells, x: str, y: str, column: str = "p_backward", ax=None, title: str | None = None,
                    levels=(0.1, 0.5, 0.9)):
    """A probability (0..1) over two axes, with iso-probability contours.

    Parameters
    ----------
    cells : DataFrame
        One row per (x, y) point with ``column``, for example the share of an ensemble's
        replicas whose whirl had turned backward to stay by the end of the run.
    """
    _check_single_valued(cells, x, y)
    fig, ax = _new_axes(ax)
    xs, ys, image = _grid_image(cells, x, y, cells[column].to_numpy(dtype=float))
    mesh = ax.pcolormesh(_edges(xs), _edges(ys), np.ma.masked_invalid(image), cmap="RdBu_r", vmin=0.0, vmax=1.0,
                         shading="flat")
    bar = fig.colorbar(mesh, ax=ax, label=label(column))
    if len(xs) > 1 and len(ys) > 1 and np.isfinite(image).all():
        styles = ["--" if abs(v - 0.5) > 1e-9 else "-" for v in levels]
        lines = ax.contour(xs, ys, image, levels=list(levels), colors="k", linewidths=0.8, linestyles=styles)
        # Every level is read off the colour bar, where its line is drawn; only the median is labelled on
        # the map, as close levels' inline labels collide where the contours bunch together.
        bar.add_lines(lines)
        if 0.5 in levels:
            ax.clabel(lines, levels=[0.5], fmt=lambda v: f"{v:.0%}", fontsize=7)
    _hatch_invalid(ax, cells, x, y, xs, ys)  # a cell with any replica the model cannot vouch for
    _set_scale(ax, x, y, xs, ys)
    if title:
        ax.set_title(title, fontsize=10)
    return fig


def survival_curves(curves, t_end_s: float, ax=None, title: str | None = None):
    """Kaplan-Meier curves of the wait for backward whirl, one per cell, with their 95 % bands and
    a tick where a replica was censored (stopped before it switched).

    Parameters
    ----------
    curves : DataFrame
        ``engine.analysis.kaplan_meier`` rows with a ``cell`` label column.
    """
    fig, ax = _new_axes(ax)
    for cell, one in curves.groupby("cell", sort=False):
        t = np.append(one["t_s"].to_numpy(), t_end_s)
        s = np.append(one["survival"].to_numpy(), one["survival"].iloc[-1])
        lower = np.append(one["lower"].to_numpy(), one["lower"].iloc[-1])
        upper = np.append(one["upper"].to_numpy(), one["upper"].iloc[-1])
        n = int(one["at_risk"].iloc[0])
        (line,) = ax.step(t, s, where="post", label=f"{cell} (n = {n})")
        ax.fill_between(t, lower, upper, step="post", color=line.get_color(), alpha=0.15, linewidth=0)
        ticks = one[one["censored"] > 0]
        ax.plot(ticks["t_s"], ticks["survival"], "|", color=line.get_color(), ms=8)
    ax.set_xlim(0.0, t_end_s)
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("share not yet whirling backward to stay")
    ax.plot([], [], "|", color="0.3", label="censored (stopped before switching)")
    ax.legend(fontsize=7)
    if title:
        ax.set_title(title + " (Kaplan-Meier, 95 % band)", fontsize=10)
    return fig


def faceted(plot, df, x: str, y: str, facet: str, ncols: int = 3, **kwargs):
    """One panel of ``plot`` (``regime_map`` or ``metric_map``) per value of ``facet``.  A metric's
    panels share one colour scale and one colour bar, so that panels that look alike are alike."""
    values = np.sort(df[facet].unique())
    nrows = math.ceil(len(values) / ncols)
    fig, axes = plt.subplots(nrows, min(ncols, len(values)), figsize=(4.2 * min(ncols, len(values)) + 1.5, 3.4 * nrows),
                             layout="constrained", squeeze=False)
    if plot is metric_map:
        kwargs = {**kwargs, "norm": metric_norm(df, kwargs["metric"], kwargs.get("valid_only", False)),
                  "colorbar": False}
    for k, value in enumerate(values):
        ax = axes.flat[k]
        scale = 1e3 if facet.endswith("_m") else 1.0
        name = facet[:-2] + " (mm)" if facet.endswith("_m") else label(facet)
        last = k == len(values) - 1
        extra = {"legend": last} if plot is not metric_map else {}
        plot(df[df[facet] == value], x, y, ax=ax, title=f"{name} = {value * scale:g}", **extra, **kwargs)
    for ax in list(axes.flat)[len(values):]:
        ax.set_visible(False)
    if plot is metric_map:
        metric, valid_only = kwargs["metric"], kwargs.get("valid_only", False)
        n_invalid = int((~df["valid"].astype(bool)).sum()) if "valid" in df.columns else 0
        mappable = plt.cm.ScalarMappable(norm=kwargs["norm"], cmap=kwargs.get("cmap") or metric_cmap(metric))
        fig.colorbar(mappable, ax=list(axes.flat[:len(values)]),
                     label=metric_label(metric) + _invalid_note(valid_only, n_invalid))
    return fig


def runup_curves(curves, omega_c_hz: float, ax=None, peaks=None, gaps_m=()):
    """Amplitude against spin speed for several run-ups, with the critical speed marked.

    Parameters
    ----------
    curves : DataFrame
        Columns ``torque_scale``, ``speed_hz`` and ``r_m`` (one run-up per torque scale).
    omega_c_hz : float
    peaks : DataFrame, optional
        Columns ``torque_scale``, ``peak_speed_hz``, ``peak_amp_m``: marked with a dot.
    gaps_m : sequence of float
        The sweep's gaps, drawn as horizontal lines: where a free run-up's orbit crosses one, the
        ring is struck.
    """
    fig, ax = _new_axes(ax)
    for k, gap in enumerate(sorted(gaps_m)):
        ax.axhline(gap * 1e3, color="0.55", lw=0.6, ls=":", label="the sweep's gaps" if k == 0 else None)
        ax.annotate(f"{gap * 1e3:g} mm", xy=(1.0, gap * 1e3), xycoords=("axes fraction", "data"), fontsize=6,
                    ha="right", va="bottom", color="0.4")
    for scale, one in curves.groupby("torque_scale"):
        ax.plot(one["speed_hz"] / omega_c_hz, one["r_m"] * 1e3, lw=0.8, label=f"{scale:.0%} torque")
    if peaks is not None:
        ax.plot(peaks["peak_speed_hz"] / omega_c_hz, peaks["peak_amp_m"] * 1e3, "ko", ms=4, label="first-passage peak")
    ax.axvline(1.0, color="0.3", ls="--", lw=0.8)
    ax.text(1.02, 0.02, r"$\omega_c$", transform=ax.get_xaxis_transform(), va="bottom")
    ax.set_xlabel(f"spin speed / omega_c (omega_c = {omega_c_hz:.2f} Hz)")
    ax.set_ylabel("R (mm)")
    ax.legend(fontsize=8)
    return fig


def orbit(traj, gap_m: float, ax=None, title: str | None = None, t_from: float = 0.0):
    """The disk-centre orbit inside the ring's clearance circle (R = gap)."""
    fig, ax = _new_axes(ax)
    part = traj[traj["t_s"] >= t_from]
    ax.plot(part["x_m"] * 1e3, part["y_m"] * 1e3, lw=0.4)
    ax.add_patch(Circle((0, 0), gap_m * 1e3, fill=False, color="k", lw=1.0, ls="--"))
    lim = max(gap_m * 1.2, float(np.nanmax(part["r_m"])) * 1.05) * 1e3
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    if title:
        ax.set_title(title, fontsize=10)
    return fig


def spectrum(traj, t_from: float = 0.0, max_hz: float | None = None, marks=None):
    """The full spectrum of the orbit x + iy from ``t_from`` on (Hann window): (frequencies in Hz,
    amplitudes in m, the mean spin in Hz, the range to show, and the lines to mark: the spin's
    +1X and -1X, then ``marks``, name -> Hz).  The range holds the strongest line, the 1X lines
    and every mark, with room."""
    part = traj[traj["t_s"] >= t_from]
    t = part["t_s"].to_numpy()
    z = (part["x_m"].to_numpy() + 1j * part["y_m"].to_numpy())
    z = (z - z.mean()) * np.hanning(len(z))
    dt = float(np.median(np.diff(t)))
    spec = np.fft.fftshift(np.abs(np.fft.fft(z))) * 2 / len(z)
    freq = np.fft.fftshift(np.fft.fftfreq(len(z), dt))
    spin_hz = float(np.mean(part["omega_rad_s"])) / (2 * np.pi) if "omega_rad_s" in part else np.nan
    lines = [("+1X", spin_hz), ("-1X", -spin_hz)] + [(name, f) for name, f in (marks or {}).items()]
    if max_hz is None:
        reach = [abs(float(freq[np.argmax(spec)]))] + [abs(f) for _, f in lines if np.isfinite(f)]
        max_hz = min(float(freq.max()), max(5.0, 1.3 * max(reach)))
    return freq, spec, spin_hz, max_hz, lines


def full_spectrum(traj, ax=None, t_from: float = 0.0, max_hz: float | None = None, marks=None):
    """|FFT of x + iy| over positive (forward) and negative (backward) frequencies, with the spin's
    +1X and -1X lines marked, and ``marks`` (name -> Hz: a measured frequency to compare with)."""
    fig, ax = _new_axes(ax)
    freq, spec, spin_hz, max_hz, marks = spectrum(traj, t_from, max_hz, marks)
    ax.plot(freq, spec * 1e3, lw=0.7)
    ax.axvline(0, color="0.5", lw=0.5)
    for name, f in marks:
        if np.isfinite(f) and abs(f) <= max_hz:
            ax.axvline(f, color="C3" if "X" in name else "C2", ls="--", lw=0.7)
            ax.annotate(name, xy=(f, 1.0), xycoords=("data", "axes fraction"), fontsize=7, ha="center", va="bottom")
    ax.set_xlim(-max_hz, max_hz)
    ax.set_xlabel("frequency (Hz): < 0 backward, > 0 forward")
    ax.set_ylabel("|X + iY| (mm)")
    return fig


def case_figure(traj, row: dict, gap_m: float, title: str | None = None):
    """One case in detail: orbit, R, F_n, spin speed, whirl ratio over time, full spectrum.

    Parameters
    ----------
    traj : DataFrame
        A recorded trajectory (``engine.simulate(..., record=dt)``).
    row : dict
        The case's metrics (for the title, and ``win_start_s`` for the analysis window).
    gap_m : float
    """
    fig = plt.figure(figsize=(12, 7.5), layout="constrained")
    grid = fig.add_gridspec(4, 3)
    t_win = window_start(row)
    where = (f"analysis window, from {t_win:.3g} s" if t_win is not None
             else "whole run: the analysis window never opened")
    t_win = t_win if t_win is not None else 0.0
    orbit(traj, gap_m, ax=fig.add_subplot(grid[0:2, 0]), title=f"orbit ({where})", t_from=t_win)
    t = traj["t_s"]
    ax = fig.add_subplot(grid[0, 1:])
    ax.plot(t, traj["r_m"] * 1e3, lw=0.6)
    ax.axhline(gap_m * 1e3, color="k", ls="--", lw=0.8)
    ax.set_ylabel("R (mm)")
    ax = fig.add_subplot(grid[1, 1:], sharex=ax)
    ax.plot(t, traj["fn_n"], lw=0.6, color="C3")
    ax.set_ylabel("F_n (N)")
    ax = fig.add_subplot(grid[2, 1:], sharex=ax)
    ax.plot(t, traj["omega_rad_s"] / (2 * math.pi), lw=0.8, color="C2")
    ax.set_ylabel("spin (Hz)")
    ax = fig.add_subplot(grid[3, 1:], sharex=ax)
    omega = traj["omega_rad_s"].to_numpy()
    ratio = np.divide(traj["psi_dot_rad_s"].to_numpy(), omega, out=np.full(len(omega), np.nan), where=omega > 0)
    # A centred moving mean over 1/200 of the run: psi' swings within one orbit of an impacting case.
    window = max(1, len(ratio) // 200)
    smooth = pd.Series(ratio).rolling(window, center=True, min_periods=1).mean()
    ax.plot(t, smooth, lw=0.8, color="C4")
    ax.axhline(0, color="0.5", lw=0.5)
    ax.set_ylabel("psi'/Omega")
    ax.set_xlabel("t (s)")
    # The model's frequency limit for the case's whirl direction (backward where it does not whirl forward).
    limit = row.get("model_max_hz", np.nan)
    side = 1.0 if row.get("whirl_direction") == "forward" else -1.0
    full_spectrum(traj, ax=fig.add_subplot(grid[2:4, 0]), t_from=t_win,
                  marks={"model max": side * limit} if np.isfinite(limit) else None)
    validity = trust_text(row) if "valid" in row else ""
    fig.suptitle(title or f"regime: {row.get('regime')}  (whirl {row.get('whirl_direction')}, "
                 f"{row.get('contact_regime')}, status {row.get('status')}){'; ' + validity if validity else ''}")
    return fig


def boundary_curves(crossings, x: str, by=None, ax=None, axis_label: str | None = None):
    """Boundary estimates (with their brackets as error bars) against an outer axis, one line per
    value of ``by`` (a column or a list of columns, e.g. ``["gap_mm", "initial"]``, so that the
    boundaries from different starts, or branches, are drawn side by side).

    Parameters
    ----------
    crossings : DataFrame
        A boundary search's ``crossings.parquet``: columns ``x``, the ``by`` columns,
        ``estimate``, ``lower``, ``upper``, ``crossing``.
    """
    fig, ax = _new_axes(ax)
    by = [by] if isinstance(by, str) else list(by or [])
    groups = crossings.groupby(by) if by else [((), crossings)]
    for value, group in groups:
        value = value if isinstance(value, tuple) else (value,)
        name = ", ".join(f"{label(b)} = {v:g}" if isinstance(v, (int, float)) else f"{b} = {v}"
                         for b, v in zip(by, value)) or "boundary"
        for k, one in group.groupby("crossing"):
            one = one.sort_values(x)
            ax.errorbar(one[x], one["estimate"], yerr=[one["estimate"] - one["lower"], one["upper"] - one["estimate"]],
                        marker="o", ms=3, lw=1, capsize=2, label=name if k == 0 else None)
    values = np.sort(crossings[x].unique())
    if len(values) > 1 and values[0] > 0 and values[-1] / values[0] > 5:
        ax.set_xscale("log")
    ax.set_xlabel(label(x))
    ax.set_ylabel(axis_label or f"{crossings['axis'].iloc[0]} at the crossing")
    ax.legend(fontsize=8)
    return fig


def _adjacent_runs(ys, grid_ys):
    """Split the sorted outer values ``ys`` into runs of neighbours on ``grid_ys`` (the search's
    outer grid): a boundary is drawn as a line only between outer points that both have it."""
    position = {float(v): i for i, v in enumerate(np.sort(np.asarray(grid_ys, dtype=float)))}
    runs, last = [], None
    for i, v in enumerate(ys):
        at = position.get(float(v))
        if runs and at is not None and last is not None and at == last + 1:
            runs[-1].append(i)
        else:
            runs.append([i])
        last = at
    return runs


def boundary_over_map(sweep_df, crossings, x: str, y: str, facet: str | None, facet_key: str | None = None,
                      outer=None, x_range=None):
    """A sweep's map of the boundary's own quantity (``x`` across, ``y`` up, one panel per
    ``facet``) with the boundary drawn on.

    The colours beneath show what the boundary's predicate tests (``PREDICATE_MAPS``: whirl
    direction under a ``backward`` boundary, contact under ``contact``, regimes under
    ``regime``), and the line's legend entry names the predicate, so the reader never
    compares a line with colours of another quantity.  ``crossings`` give the boundary along
    ``x`` (their ``estimate``) at each ``y``; ``facet_key`` is the crossings' column holding the
    facet value in the units the sweep uses (e.g. ``gap_mm`` against a sweep's ``gap_m``: the
    values are matched after converting mm to m).

    ``outer`` (a DataFrame of the search's outer points, in the crossings' columns) breaks a
    line where an outer point between two crossings has none (a no-contact band, say): the line
    joins only neighbouring outer points.  A panel without a line says why: the search did not
    look at its facet value (given ``outer``), or found no crossing over ``x_range`` (the search's
    axis range) when given.
    """
    predicate = str(crossings["predicate"].iloc[0]) if len(crossings) else "regime"
    column, colours = PREDICATE_MAPS[predicate]
    line = Line2D([], [], color="k", marker=".", lw=1, label=f"boundary of predicate '{predicate}'")
    searched = None  # the facet values the search looked at
    if facet is None:
        fig = category_map(sweep_df, x, y, column, colours, extra_handles=[line])
        panels = [(fig.axes[0], crossings, outer)]
    else:
        fig = faceted(category_map, sweep_df, x, y, facet, column=column, colours=colours, extra_handles=[line])
        values = np.sort(sweep_df[facet].unique())
        key = facet_key or facet
        scale = 1e-3 if key.endswith("_mm") and facet.endswith("_m") else 1.0
        panels = [(ax, crossings[np.isclose(crossings[key] * scale, v)],
                   None if outer is None else outer[np.isclose(outer[key] * scale, v)])
                  for ax, v in zip(fig.axes, values)]
        if outer is not None:
            searched = ", ".join(f"{v:g}" for v in np.sort(outer[key].unique()))
    fig.suptitle(f"{label(column)} beneath, boundary of predicate '{predicate}' on top"
                 + ("; a line breaks where an outer point has no crossing" if outer is not None else ""), fontsize=10)
    for ax, part, points in panels:
        if part.empty:
            if points is not None and points.empty:  # the search did not look at this panel's facet value
                note = f"not searched: the boundary's {label(facet_key or facet)} are {searched}"
            else:
                span = f" in {label(x)} {x_range[0]:g} to {x_range[1]:g}" if x_range is not None else ""
                note = f"no crossing{span}:\n'{predicate}' does not change along it"
            ax.text(0.5, 0.5, note, ha="center", va="center", transform=ax.transAxes, fontsize=8,
                    bbox=dict(boxstyle="round", fc="white", ec="0.5", alpha=0.85))
            continue
        for _, one in part.groupby("crossing"):
            one = one.sort_values(y)
            runs = [range(len(one))] if points is None else _adjacent_runs(one[y].to_numpy(), points[y].unique())
            for run in runs:
                piece = one.iloc[list(run)]
                ax.plot(piece["estimate"], piece[y], "w-", lw=2.2)
                ax.plot(piece["estimate"], piece[y], "k.-", lw=1, ms=4)
    return fig

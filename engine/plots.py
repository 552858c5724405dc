"""Figures from maps and single cases.  Each function takes a DataFrame (and an Axes where it
draws one panel) and returns the Figure; none computes physics.

Colours: one fixed colour per regime, so every map reads the same; failed and diverged
cases are drawn in black and dark red with a cross, never hidden; a cell that cannot be
trusted as the rig's is hatched for its reason (``UNTRUSTED_HATCHES``), a cell without a value
is grey, and lengths are drawn in mm.
"""
from __future__ import annotations

import math
import textwrap

import matplotlib

matplotlib.use("Agg")  # files only: no display is needed or assumed
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Circle, Patch, Rectangle  # noqa: E402

from .analysis import trust_text, untrusted_marks, window_start  # noqa: E402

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

# Units from the column-name suffixes, for axis labels and colour bars (the longer suffix first).
_SUFFIX_UNITS = (("_rad_s", "rad/s"), ("_m_s", "m/s"), ("_hz", "Hz"), ("_mm", "mm"), ("_m", "mm"), ("_nm", "N m"),
                 ("_n", "N"), ("_j", "J"), ("_pa", "Pa"), ("_kg", "kg"), ("_rad", "rad"), ("_s", "s"))


#: Axis labels in the notation of the physics notes, where the column name is not it.
_LABELS = {"mu": "friction coefficient μ", "speed_hz": "spin speed Ω (Hz)", "gap_m": "radial gap δ (mm)",
           "torque_scale": "motor-torque scale s (%)", "whirl_ratio": "whirl ratio ψ'/Ω",
           "m_s": "ring mass m_s (kg)", "k_s": "support stiffness k_s (N/m)", "c_s": "support damping c_s (N s/m)",
           "J_m": "motor inertia J_m (kg m²)"}
#: Columns whose names end in ``_m`` that are not lengths in metres.
_NOT_LENGTHS = ("J_m",)


def label(column: str) -> str:
    """'gap_m' -> 'radial gap δ (mm)', 'win_fn_mean_n' -> 'win fn mean (N)': the column in the units it
    is drawn in (``display_scale``)."""
    if column in _LABELS:
        return _LABELS[column]
    for suffix, unit in _SUFFIX_UNITS:
        if column.endswith(suffix):
            return f"{column[: -len(suffix)].replace('_', ' ')} ({unit})"
    return column.replace("_", " ")


def display_scale(column: str) -> float:
    """What a column's values are multiplied by where they are drawn: lengths (``_m``, metres in
    the map) are drawn in mm, the scale of a gap and an orbit; everything else as stored."""
    return 1e3 if column.endswith("_m") and column not in _NOT_LENGTHS else 1.0


def named_value(column: str, value) -> str:
    """'radial gap δ (mm) = 0.9' for ``gap_m`` = 0.0009: a value with its label, in display units."""
    return f"{label(column)} = {value * display_scale(column):g}"


def _in_display_units(df: pd.DataFrame, columns) -> pd.DataFrame:
    """``df`` with ``columns`` in the units they are drawn in (``display_scale``)."""
    scaled = {c: df[c] * display_scale(c) for c in dict.fromkeys(columns) if c in df and display_scale(c) != 1.0}
    return df.assign(**scaled) if scaled else df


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


def is_log_spread(values) -> bool:
    """Whether an axis over the sorted ``values`` is drawn on a log scale: positive values over more
    than a factor 5 (the static maps' and the page's axes alike)."""
    values = np.asarray(values, dtype=float)
    return len(values) > 1 and bool(np.all(values > 0)) and values[-1] / values[0] > 5


def log_ticks(values) -> list[float]:
    """Plain-number ticks at 1-2-5 steps over the sorted ``values`` of a log axis (a log axis's own
    ticks are its decades alone, 10^0 and 10^1, which cannot be read 2.29 Hz off)."""
    lo, hi = np.floor(np.log10(values[0])), np.ceil(np.log10(values[-1]))
    ticks = [m * 10.0 ** e for e in np.arange(lo, hi + 1) for m in (1, 2, 5)]
    return [float(t) for t in ticks if values[0] * 0.8 <= t <= values[-1] * 1.25]


def _edges(v):
    v = np.asarray(v, dtype=float)
    if len(v) == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5]) if v[0] == 0 else np.array([v[0] * 0.9, v[0] * 1.1])
    if is_log_spread(v):  # log-spaced axes get geometric edges
        mid = np.sqrt(v[1:] * v[:-1])
        return np.concatenate([[v[0] ** 2 / mid[0]], mid, [v[-1] ** 2 / mid[-1]]])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def _set_scale(ax, x, y, xs, ys):
    """Log axes for values spread over more than a factor 5 (``is_log_spread``), with plain-number
    ticks at 1-2-5 steps (``log_ticks``)."""
    from matplotlib.ticker import FixedFormatter, FixedLocator, NullFormatter, ScalarFormatter

    for values, setter, axis in ((xs, ax.set_xscale, ax.xaxis), (ys, ax.set_yscale, ax.yaxis)):
        if is_log_spread(values):
            setter("log")
            axis.set_major_locator(FixedLocator(log_ticks(values)))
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
                 title: str | None = None, extra_handles=(), legend_frame=None):
    """One colour per value of a label column over two axes.

    Failed and diverged cases are crossed, and every cell that cannot be trusted as the rig's is
    hatched, each reason its own hatch and legend entry (``UNTRUSTED_HATCHES``: invalid, beyond the
    model's frequency range, beyond the rig's strength), so no such cell looks like a trusted one.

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
    legend_frame : DataFrame, optional
        The rows the legend speaks for (default ``df``): a faceted figure's whole frame, so that its
        one legend covers every panel.
    """
    _check_single_valued(df, x, y)
    fig, ax = _new_axes(ax)
    _category_panel(ax, _in_display_units(df, (x, y)), x, y, column, colours)
    if title:
        ax.set_title(title, fontsize=10)
    if legend:
        frame = df if legend_frame is None else legend_frame
        category_legend(ax, frame[column], colours, [*extra_handles, *untrusted_handles(frame)])
    return fig


def _category_panel(ax, df, x, y, column, colours) -> None:
    """``category_map``'s cells, crosses and hatches, from a frame in display units."""
    names = list(colours)
    codes = df[column].astype(str).map({n: i for i, n in enumerate(names)}).to_numpy(dtype=float)
    xs, ys, image = _grid_image(df, x, y, codes)
    cmap = ListedColormap(list(colours.values()))
    ax.pcolormesh(_edges(xs), _edges(ys), np.ma.masked_invalid(image), cmap=cmap, vmin=-0.5,
                  vmax=len(names) - 0.5, shading="flat")
    bad = df[df[column].astype(str).isin(FAILED_REGIMES)]
    if len(bad):
        ax.scatter(bad[x], bad[y], marker="x", color="white", s=25, linewidths=1.2, zorder=3)
    _mark_untrusted(ax, df, x, y, xs, ys)
    _set_scale(ax, x, y, xs, ys)
    mark_critical_speed(ax, df, x, y)


#: How a map marks an untrusted cell, per ``engine.analysis.untrusted_marks`` column: (hatch, legend
#: words).  A cell beyond both the model's range and the rig's strength carries both hatches.
UNTRUSTED_HATCHES = {
    "invalid": ("////", "invalid (see invalid_reason)"),
    "beyond_model_range": ("\\\\\\\\", "valid, beyond the model's frequency range"),
    "beyond_rig_strength": ("....", "valid, beyond the rig's strength (rig_limit)"),
}


def _mark_untrusted(ax, df, x, y, xs, ys) -> None:
    """Hatch every untrusted cell (``engine.analysis.untrusted_marks``), each reason its own hatch
    (``UNTRUSTED_HATCHES``)."""
    marks = untrusted_marks(df)
    ex, ey = _edges(xs), _edges(ys)
    for mark, (hatch, _) in UNTRUSTED_HATCHES.items():
        marked = df[marks[mark]]
        for xv, yv in zip(marked[x], marked[y]):
            i, j = np.searchsorted(xs, xv), np.searchsorted(ys, yv)
            ax.add_patch(Rectangle((ex[i], ey[j]), ex[i + 1] - ex[i], ey[j + 1] - ey[j], fill=False, hatch=hatch,
                                   edgecolor="0.15", linewidth=0, zorder=2))


def untrusted_handles(df, words: dict | None = None) -> list:
    """The legend entries of the hatches ``_mark_untrusted`` draws on the rows ``df``, each with its
    count (new artists for each legend); ``words`` replaces a mark's own words where given."""
    counts = untrusted_marks(df).sum()
    return [Patch(facecolor="white", edgecolor="0.15", hatch=hatch,
                  label=f"{(words or {}).get(mark, own)}: {_count(counts[mark])}")
            for mark, (hatch, own) in UNTRUSTED_HATCHES.items() if counts[mark]]


def _count(n: int) -> str:
    return f"{n} cell" if n == 1 else f"{n} cells"


def untrusted_legend(fig, df) -> None:
    """The hatches' legend of a figure whose panels have no legend of their own (a metric's), below
    them."""
    handles = untrusted_handles(df)
    if handles:
        from matplotlib.layout_engine import ConstrainedLayoutEngine

        outside = isinstance(fig.get_layout_engine(), ConstrainedLayoutEngine)
        columns = max(1, min(len(handles), int(fig.get_figwidth() // 3.4)))  # an entry is about 3 inches wide
        fig.legend(handles=handles, loc="outside lower center" if outside else "lower center", ncols=columns,
                   fontsize=7, frameon=False)


def _impacting(df, direction: str):
    """The impacting cells of ``df`` whose whirl is ``direction``."""
    if "whirl_direction" not in df:
        return df.iloc[:0]
    return df[(df["regime"].astype(str) == "impacting") & (df["whirl_direction"].astype(str) == direction)]


def regime_map(df, x: str, y: str, ax=None, legend: bool = True, title: str | None = None, legend_frame=None):
    """Regimes over two axes, one colour each (``category_map``); an impacting cell also
    shows its whirl direction, a triangle up (forward) or down (backward)."""
    _check_single_valued(df, x, y)
    fig, ax = _new_axes(ax)
    shown = _in_display_units(df, (x, y))
    _category_panel(ax, shown, x, y, "regime", REGIME_COLOURS)
    for direction, marker in DIRECTION_MARKERS.items():
        part = _impacting(shown, direction)
        if len(part):
            ax.scatter(part[x], part[y], marker=marker, s=16, color="0.15", linewidths=0, zorder=3)
    if title:
        ax.set_title(title, fontsize=10)
    if legend:
        regime_legend(ax, df if legend_frame is None else legend_frame)
    return fig


def regime_legend(ax, df) -> None:
    """The legend of a regime map of the rows ``df`` (a faceted figure's whole frame): their regimes,
    the impacting cells' whirl marks and the untrusted cells' hatches."""
    handles = [Line2D([], [], marker=marker, ls="", color="0.15", label=f"impacting, {direction} whirl")
               for direction, marker in DIRECTION_MARKERS.items() if len(_impacting(df, direction))]
    category_legend(ax, df["regime"], REGIME_COLOURS, handles + untrusted_handles(df))


#: The colour of a cell that has the same regime in both maps of a comparison.
SAME_COLOUR = "#ffffff"


def difference_map(pairs, x: str, y: str, ax=None, legend: bool = True, title: str | None = None,
                   names=("a", "b"), legend_regimes=None, legend_frame=None):
    """Where two maps of the same grid differ: a cell whose regime is the same in both is white;
    one that differs takes the colour of its regime in the second map (``regime_b``) and is
    outlined, with the first map's regime drawn as a small square of its colour in the corner.
    A cell untrusted in either map is hatched for its reason, as ``category_map`` hatches.

    Parameters
    ----------
    pairs : DataFrame
        One row per cell: ``x``, ``y``, ``regime_a``, ``regime_b``, and ``valid``, ``in_model_range``,
        ``within_rig_limits`` of both (``engine.analysis.paired_cells``).
    names : (str, str)
        The two maps' names, for the legend.
    legend_regimes : sequence of str, optional
        The regimes the legend lists (default: those of the legend frame's differing cells).
    legend_frame : DataFrame, optional
        The pairs the legend speaks for (default ``pairs``), as ``category_map``'s.
    """
    _check_single_valued(pairs, x, y)
    fig, ax = _new_axes(ax)
    shown = _in_display_units(pairs, (x, y))
    a, b = shown["regime_a"].astype(str), shown["regime_b"].astype(str)
    differ = (a != b).to_numpy()
    names_b = list(REGIME_COLOURS)
    codes = np.where(differ, b.map({n: i for i, n in enumerate(names_b)}).to_numpy(dtype=float), len(names_b))
    xs, ys, image = _grid_image(shown, x, y, codes)
    cmap = ListedColormap(list(REGIME_COLOURS.values()) + [SAME_COLOUR])
    ax.pcolormesh(_edges(xs), _edges(ys), np.ma.masked_invalid(image), cmap=cmap, vmin=-0.5,
                  vmax=len(names_b) + 0.5, shading="flat", edgecolors="face")
    changed = shown[differ]
    if len(changed):
        ax.scatter(changed[x], changed[y], marker="s", s=9, c=[REGIME_COLOURS[r] for r in a[differ]],
                   edgecolors="0.1", linewidths=0.4, zorder=3)
    _mark_untrusted(ax, shown, x, y, xs, ys)
    _set_scale(ax, x, y, xs, ys)
    ax.set_title((title + ": " if title else "") + f"{int(differ.sum())} of {len(pairs)} cells differ", fontsize=10)
    if legend:
        frame = pairs if legend_frame is None else legend_frame
        extra = [Patch(facecolor=SAME_COLOUR, edgecolor="0.4", label="same regime in both"),
                 Line2D([], [], marker="s", ls="", color="0.5", markeredgecolor="0.1",
                        label=f"small square: the regime in {names[0]}"),
                 *untrusted_handles(frame, {mark: f"{words} in either map"
                                            for mark, (_, words) in UNTRUSTED_HATCHES.items()})]
        if legend_regimes is None:
            differing = frame[frame["regime_a"].astype(str) != frame["regime_b"].astype(str)]
            legend_regimes = [*differing["regime_b"].astype(str), *differing["regime_a"].astype(str)]
        category_legend(ax, legend_regimes, REGIME_COLOURS, extra)
        ax.get_legend().set_title(f"regime in {names[1]} (cell) and {names[0]} (square)", prop={"size": 7})
    return fig


def category_legend(ax, values, colours: dict, extra_handles=()) -> None:
    """A legend of the labels that occur in ``values``, in the fixed order, right of ``ax``."""
    present = set(map(str, values))
    handles = [Patch(facecolor=c, edgecolor="0.4", label=n.replace("_", " "))
               for n, c in colours.items() if n in present]
    ax.legend(handles=handles + list(extra_handles), fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0),
              frameon=False)


#: Metrics whose sign means something (backward < 0 < forward, below < 0 < above a closed form):
#: drawn on a diverging scale centred at 0.
SIGNED_METRICS = ("whirl_ratio", "whirl_freq_hz", "whirl_speed_rad_s")
#: The colour of a map cell without a value (no case there, or a metric that does not apply): no
#: colour of any scale, and never white, the diverging scales' 0.
MISSING_COLOUR = "0.6"


def is_signed(metric: str) -> bool:
    return metric in SIGNED_METRICS or metric.startswith("dev_")


def metric_cmap(metric: str) -> str:
    """The colour map of a metric: diverging for a signed one (``is_signed``), viridis otherwise."""
    return "RdBu_r" if is_signed(metric) else "viridis"


def metric_colormap(metric: str, cmap: str | None = None):
    """The Colormap a metric is drawn with (``cmap``, default ``metric_cmap``), grey where a cell has
    no value (``MISSING_COLOUR``)."""
    from matplotlib import colormaps

    return colormaps[cmap or metric_cmap(metric)].with_extremes(bad=MISSING_COLOUR)


def metric_label(metric: str) -> str:
    """A colour bar's label: the metric and its unit, and for a ``dev_*`` column what it is, a
    relative deviation from its closed form (``engine.metrics.predict``)."""
    if metric.startswith("dev_"):
        return f"{metric}: relative deviation from the closed form (0: as predicted)"
    return label(metric)


def metric_norm(df, metric: str, valid_only: bool = False):
    """One colour scale for every panel of a figure, in display units: from the finite values of the
    whole frame (its valid cells only, with ``valid_only``).  A signed metric is centred at 0: each
    side its own slope where it has values on both (a forward whirl ratio of +1 beside backward ones
    of -55 is still red, and ``metric_colorbar`` ticks both sides), else symmetric about 0."""
    from matplotlib.colors import Normalize, TwoSlopeNorm

    values = df[metric].to_numpy(dtype=float) * display_scale(metric)
    if valid_only and "valid" in df.columns:
        values = values[df["valid"].astype(bool).to_numpy()]
    values = values[np.isfinite(values)]
    if not len(values):
        return Normalize()
    lo, hi = float(values.min()), float(values.max())
    if is_signed(metric):
        if lo < 0.0 < hi:
            return TwoSlopeNorm(vcenter=0.0, vmin=lo, vmax=hi)
        reach = max(abs(lo), abs(hi)) or 1.0
        return Normalize(vmin=-reach, vmax=reach)
    return Normalize(vmin=lo, vmax=hi if hi > lo else lo + (abs(lo) or 1.0))


def signed_ticks(norm, n: int = 4) -> list[float]:
    """Ticks of a ``TwoSlopeNorm`` colour bar, each side its own steps (a colour bar ticks the long
    side alone, and leaves the short one blank)."""
    from matplotlib.ticker import MaxNLocator

    sides = (MaxNLocator(n).tick_values(norm.vmin, 0.0), MaxNLocator(n).tick_values(0.0, norm.vmax))
    return sorted({float(t) for side in sides for t in side if norm.vmin <= t <= norm.vmax})


def metric_colorbar(fig, mappable, ax, metric: str, hidden: bool = False, missing: bool = False):
    """The colour bar of a metric map: its label and unit, what is left out (``hidden``: the invalid
    cells, with ``valid_only``; ``missing``: grey cells without a value), ticks on both sides of 0 on a
    two-slope scale."""
    from matplotlib.colors import TwoSlopeNorm

    note = (" (valid cells only)" if hidden else "") + ("; grey: no value" if missing else "")
    # Wrapped: a deviation's label is longer than a panel is high.
    bar = fig.colorbar(mappable, ax=ax, label="\n".join(textwrap.wrap(metric_label(metric) + note, 48)))
    if isinstance(mappable.norm, TwoSlopeNorm):
        bar.set_ticks(signed_ticks(mappable.norm))
    return bar


def _metric_image(df, x, y, metric, hidden):
    """(xs, ys, image) of a metric over a frame in display units, NaN where there is no value (or an
    invalid cell's, when ``hidden``)."""
    values = df[metric].to_numpy(dtype=float)
    if hidden:
        values = np.where(df["valid"].astype(bool).to_numpy(), values, np.nan)
    return _grid_image(df, x, y, values)


def metric_map(df, x: str, y: str, metric: str, ax=None, title: str | None = None, cmap: str | None = None,
               valid_only: bool = False, norm=None, colorbar: bool = True, legend: bool = True, legend_frame=None):
    """A metric column as continuous colour over two axes, with a colour bar in its unit (lengths in
    mm), grey where a cell has no value.

    Untrusted cells are hatched as on the regime maps, with their legend below; ``valid_only`` also
    leaves the invalid cells' colour blank, so that a colour scale is not set by values the contact
    model cannot vouch for.  ``norm`` (default ``metric_norm`` of ``df``) is the colour scale:
    ``faceted`` gives every panel the figure's one.  A signed metric (``is_signed``) takes a
    diverging map centred at 0.
    """
    _check_single_valued(df, x, y)
    fig, ax = _new_axes(ax)
    shown = _in_display_units(df, (x, y, metric))
    hidden = valid_only and "valid" in df.columns
    xs, ys, image = _metric_image(shown, x, y, metric, hidden)
    norm = norm or metric_norm(df, metric, valid_only)
    mesh = ax.pcolormesh(_edges(xs), _edges(ys), np.ma.masked_invalid(image), cmap=metric_colormap(metric, cmap),
                         norm=norm, shading="flat")
    _mark_untrusted(ax, shown, x, y, xs, ys)
    if colorbar:
        metric_colorbar(fig, mesh, ax, metric, hidden, missing=bool(np.isnan(image).any()))
    if legend:
        untrusted_legend(fig, df if legend_frame is None else legend_frame)
    _set_scale(ax, x, y, xs, ys)
    mark_critical_speed(ax, df, x, y)
    if title:
        ax.set_title(title, fontsize=10)
    return fig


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
                    levels=(0.1, 0.5, 0.9), legend: bool = True, legend_frame=None):
    """A probability (0..1) over two axes, with iso-probability contours; a cell with a replica
    that cannot be trusted is hatched as on the regime maps, with the hatches' legend below.

    Parameters
    ----------
    cells : DataFrame
        One row per (x, y) point with ``column``, for example the share of an ensemble's
        replicas whose whirl had turned backward to stay by the end of the run.
    legend_frame : DataFrame, optional
        The cells the hatches' legend speaks for (default ``cells``), as ``category_map``'s.
    """
    _check_single_valued(cells, x, y)
    fig, ax = _new_axes(ax)
    shown = _in_display_units(cells, (x, y))
    xs, ys, image = _grid_image(shown, x, y, shown[column].to_numpy(dtype=float))
    mesh = ax.pcolormesh(_edges(xs), _edges(ys), np.ma.masked_invalid(image),
                         cmap=metric_colormap(column, "RdBu_r"), vmin=0.0, vmax=1.0, shading="flat")
    bar = fig.colorbar(mesh, ax=ax, label=label(column) + ("; grey: no value" if np.isnan(image).any() else ""))
    if len(xs) > 1 and len(ys) > 1 and np.isfinite(image).all():
        styles = ["--" if abs(v - 0.5) > 1e-9 else "-" for v in levels]
        lines = ax.contour(xs, ys, image, levels=list(levels), colors="k", linewidths=0.8, linestyles=styles)
        # Every level is read off the colour bar, where its line is drawn; only the median is labelled on
        # the map, as close levels' inline labels collide where the contours bunch together.
        bar.add_lines(lines)
        if 0.5 in levels:
            ax.clabel(lines, levels=[0.5], fmt=lambda v: f"{v:.0%}", fontsize=7)
    _mark_untrusted(ax, shown, x, y, xs, ys)
    if legend:
        untrusted_legend(fig, cells if legend_frame is None else legend_frame)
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
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)  # beside, never over a curve
    if title:
        ax.set_title(title + " (Kaplan-Meier, 95 % band)", fontsize=10)
    return fig


def faceted(plot, df, x: str, y: str, facet: str, ncols: int = 3, **kwargs):
    """One panel of ``plot`` (``regime_map``, ``category_map``, ``metric_map``, ``difference_map`` or
    ``probability_map``) per value of ``facet``, and one legend for the whole frame.  A metric's panels
    share one colour scale and one colour bar, so that panels that look alike are alike."""
    values = np.sort(df[facet].unique())
    nrows = math.ceil(len(values) / ncols)
    fig, axes = plt.subplots(nrows, min(ncols, len(values)), figsize=(4.2 * min(ncols, len(values)) + 1.5, 3.4 * nrows),
                             layout="constrained", squeeze=False)
    if plot is metric_map:
        kwargs = {**kwargs, "norm": metric_norm(df, kwargs["metric"], kwargs.get("valid_only", False)),
                  "colorbar": False}
    missing = False
    for k, value in enumerate(values):
        ax = axes.flat[k]
        panel = df[df[facet] == value]
        plot(panel, x, y, ax=ax, title=named_value(facet, value), legend=k == len(values) - 1, legend_frame=df,
             **kwargs)
        if plot is metric_map:
            hidden = kwargs.get("valid_only", False) and "valid" in df.columns
            missing |= bool(np.isnan(_metric_image(panel, x, y, kwargs["metric"], hidden)[2]).any())
    for ax in list(axes.flat)[len(values):]:
        ax.set_visible(False)
    if plot is metric_map:
        metric = kwargs["metric"]
        mappable = plt.cm.ScalarMappable(norm=kwargs["norm"], cmap=metric_colormap(metric, kwargs.get("cmap")))
        metric_colorbar(fig, mappable, list(axes.flat[:len(values)]), metric,
                        kwargs.get("valid_only", False) and "valid" in df.columns, missing)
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
    gap_labels = []
    for k, gap in enumerate(sorted(gaps_m)):
        ax.axhline(gap * 1e3, color="0.55", lw=0.6, ls=":", label="the sweep's gaps" if k == 0 else None)
        gap_labels.append(ax.annotate(f"{gap * 1e3:g} mm", xy=(1.0, gap * 1e3), xycoords=("axes fraction", "data"),
                                      xytext=(3, 0), textcoords="offset points", fontsize=6, ha="left", va="center",
                                      color="0.4", annotation_clip=False))
    for scale, one in curves.groupby("torque_scale"):
        ax.plot(one["speed_hz"] / omega_c_hz, one["r_m"] * 1e3, lw=0.8, label=f"{scale:.0%} torque")
    if peaks is not None:
        ax.plot(peaks["peak_speed_hz"] / omega_c_hz, peaks["peak_amp_m"] * 1e3, "ko", ms=4, label="first-passage peak")
    ax.axvline(1.0, color="0.3", ls="--", lw=0.8)
    ax.text(1.02, 0.02, r"$\omega_c$", transform=ax.get_xaxis_transform(), va="bottom")
    ax.set_xlabel(f"spin speed / omega_c (omega_c = {omega_c_hz:.2f} Hz)")
    ax.set_ylabel("R (mm)")
    # Below the axes, never over a curve; the gaps' labels right of it, moved apart where gaps lie close.
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncols=4, frameon=False)
    declutter(fig, gap_labels, (0.0, 1.0))
    return fig


def declutter(fig, texts, step) -> None:
    """Move each text after the first (annotations placed in offset points) by ``step`` (a direction in
    text heights and widths: (0, 1) is up a line) until it overlaps none before it, once the figure's
    layout has placed them: labels at close values stay readable."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    placed = []
    for text in texts:
        box = text.get_window_extent(renderer)
        points = 72.0 / fig.dpi
        for _ in range(len(texts)):
            if not any(box.overlaps(other) for other in placed):
                break
            x, y = text.xyann
            # A tenth more than its size: boxes that touch read as one label.
            text.xyann = (x + 1.1 * step[0] * box.width * points, y + 1.1 * step[1] * box.height * points)
            box = text.get_window_extent(renderer)
        placed.append(box)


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
    +1X and -1X lines marked, and ``marks`` (name -> Hz: a measured frequency or a limit to compare
    with); marks' names that would overlap are stacked."""
    fig, ax = _new_axes(ax)
    freq, spec, spin_hz, max_hz, marks = spectrum(traj, t_from, max_hz, marks)
    ax.plot(freq, spec * 1e3, lw=0.7)
    ax.axvline(0, color="0.5", lw=0.5)
    names = []
    for name, f in sorted(marks, key=lambda mark: mark[1]):
        if np.isfinite(f) and abs(f) <= max_hz:
            ax.axvline(f, color="C3" if "X" in name else "C2", ls="--", lw=0.7)
            names.append(ax.annotate(name, xy=(f, 1.0), xycoords=("data", "axes fraction"), xytext=(0, 1),
                                     textcoords="offset points", fontsize=7, ha="center", va="bottom"))
    ax.set_xlim(-max_hz, max_hz)
    ax.set_xlabel("frequency (Hz): < 0 backward, > 0 forward")
    ax.set_ylabel("|X + iY| (mm)")
    declutter(fig, names, (0.0, 1.0))
    return fig


def spectrum_marks(row) -> dict:
    """The marks a case's spectrum carries besides the spin's 1X lines, name -> Hz: the model's
    frequency limit on the side the case whirls (backward where it does not whirl forward), beyond
    which no whirl line is the model's."""
    limit = row.get("model_max_hz", np.nan)
    if limit is None or not np.isfinite(limit):
        return {}
    return {"model max": (1.0 if row.get("whirl_direction") == "forward" else -1.0) * float(limit)}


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
    validity = trust_text(row) if "valid" in row else ""
    heading = title or (f"regime: {row.get('regime')}  (whirl {row.get('whirl_direction')}, "
                        f"{row.get('contact_regime')}, status {row.get('status')}){'; ' + validity if validity else ''}")
    fig.suptitle("\n".join(textwrap.wrap(heading, 110)))  # every reason it is not trusted, on the page
    # Last, once every other panel and the title hold their place: its marks' names are placed apart.
    full_spectrum(traj, ax=fig.add_subplot(grid[2:4, 0]), t_from=t_win, marks=spectrum_marks(row))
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
    axis = str(crossings["axis"].iloc[0])
    sx, sy = display_scale(x), display_scale(axis)
    for value, group in groups:
        value = value if isinstance(value, tuple) else (value,)
        name = ", ".join(named_value(b, v) if isinstance(v, (int, float)) else f"{b} = {v}"
                         for b, v in zip(by, value)) or "boundary"
        for k, one in group.groupby("crossing"):
            one = one.sort_values(x)
            ax.errorbar(one[x] * sx, one["estimate"] * sy, marker="o", ms=3, lw=1, capsize=2,
                        yerr=[(one["estimate"] - one["lower"]) * sy, (one["upper"] - one["estimate"]) * sy],
                        label=name if k == 0 else None)
    if is_log_spread(np.sort(crossings[x].unique())):
        ax.set_xscale("log")
    ax.set_xlabel(label(x))
    ax.set_ylabel(axis_label or f"{label(axis)} at the crossing")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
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
                span = (f" in {label(x)} {x_range[0] * display_scale(x):g} to {x_range[1] * display_scale(x):g}"
                        if x_range is not None else "")
                note = f"no crossing{span}:\n'{predicate}' does not change along it"
            ax.text(0.5, 0.5, note, ha="center", va="center", transform=ax.transAxes, fontsize=8,
                    bbox=dict(boxstyle="round", fc="white", ec="0.5", alpha=0.85))
            continue
        for _, one in part.groupby("crossing"):
            one = one.sort_values(y)
            runs = [range(len(one))] if points is None else _adjacent_runs(one[y].to_numpy(), points[y].unique())
            for run in runs:
                piece = one.iloc[list(run)]
                along, up = piece["estimate"] * display_scale(x), piece[y] * display_scale(y)  # as the map draws
                ax.plot(along, up, "w-", lw=2.2)
                ax.plot(along, up, "k.-", lw=1, ms=4)
    return fig

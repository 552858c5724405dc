"""Statistics of a map's cells: where a regime sets in along an axis (``onset``), survival of the
wait for backward whirl, binomial intervals, and where a row's analysis window opened
(``window_start``).

An ensemble's replicas each wait for backward whirl to set in (``backward_onset_s``), and a
replica that stops first (a run-up on its speed target, a diverged case, the end of the run) is
censored at its own end time (``t_final_s``).  The share that switched by the end is then biased
wherever the replicas stop at different times; the Kaplan-Meier product-limit estimator is not
(any survival-analysis text, e.g. Klein & Moeschberger, *Survival Analysis*, 2003, ch. 4).
"""
from __future__ import annotations

import math
import warnings

import numpy as np
import pandas as pd

from . import rig

#: The normal quantile of a two-sided 95 % interval.
Z_95 = 1.959963984540054


def window_start(row) -> float | None:
    """When the row's analysis window opened (its ``win_start_s``): the labels and window metrics
    were judged on the run from there on, whether the window opened at ``window_start_fraction`` of
    the run, at a run-up's speed mark or early for a settled case.  None where it never opened (a
    case that failed, or stopped, first)."""
    start = row.get("win_start_s", math.nan)
    return None if start is None or not math.isfinite(float(start)) else float(start)


def kaplan_meier(time_s, event, z: float = Z_95) -> pd.DataFrame:
    """The product-limit estimate of the survival function of waiting times.

    Parameters
    ----------
    time_s : array_like
        Each replica's time (s): its onset where ``event``, else the time it was censored at.
    event : array_like of bool
        True where the event (backward whirl set in) was seen.
    z : float
        The normal quantile of the band (1.96 for 95 %).

    Returns
    -------
    DataFrame
        One row at t = 0 and one at every distinct time: ``t_s``, ``survival`` (the share still
        waiting just after t), ``lower`` and ``upper`` (Greenwood's variance on log(-log S), the
        Kalbfleisch-Prentice band, which stays inside [0, 1]), ``at_risk`` (replicas still
        waiting just before t), ``events`` and ``censored`` at t.
    """
    t = np.asarray(time_s, dtype=float)
    d = np.asarray(event, dtype=bool)
    if t.shape != d.shape or t.ndim != 1:
        raise ValueError("time_s and event must be one-dimensional and of the same length")
    if np.isnan(t).any():
        raise ValueError("every replica needs a time: its onset, or the time it was censored at")
    times = np.unique(t)
    at_risk = np.array([(t >= u).sum() for u in times])
    events = np.array([(d & (t == u)).sum() for u in times])
    censored = np.array([(~d & (t == u)).sum() for u in times])
    factor = 1.0 - events / at_risk
    survival = np.cumprod(factor)
    with np.errstate(divide="ignore", invalid="ignore"):
        greenwood = np.cumsum(np.where(at_risk > events, events / (at_risk * (at_risk - events)), np.inf))
        log_log = np.log(-np.log(survival))
        spread = z * np.sqrt(greenwood) / np.abs(np.log(survival))
        lower = np.exp(-np.exp(log_log + spread))
        upper = np.exp(-np.exp(log_log - spread))
    lower = np.where(survival >= 1.0, 1.0, np.where(survival <= 0.0, 0.0, lower))
    upper = np.where(survival >= 1.0, 1.0, np.where(survival <= 0.0, 0.0, upper))
    rows = pd.DataFrame({"t_s": times, "survival": survival, "lower": lower, "upper": upper, "at_risk": at_risk,
                         "events": events, "censored": censored})
    if len(times) and times[0] <= 0.0:
        return rows
    start = pd.DataFrame({"t_s": [0.0], "survival": [1.0], "lower": [1.0], "upper": [1.0], "at_risk": [len(t)],
                          "events": [0], "censored": [0]})
    return pd.concat([start, rows], ignore_index=True)


def survival_at(curve: pd.DataFrame, t_s: float) -> pd.Series:
    """The row of a ``kaplan_meier`` curve in force at ``t_s`` (its step function, right-continuous)."""
    return curve[curve["t_s"] <= t_s].iloc[-1]


def wilson_interval(k, n, z: float = Z_95) -> tuple[np.ndarray, np.ndarray]:
    """Wilson's score interval for a proportion k / n (Wilson 1927): good at small n and at 0 or n,
    where the normal interval collapses.  NaN where n = 0."""
    k = np.asarray(k, dtype=float)
    n = np.asarray(n, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        p = k / n
        centre = (p + z * z / (2 * n)) / (1 + z * z / n)
        half = z / (1 + z * z / n) * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return centre - half, centre + half


def cell_survival(cell: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """(time_s, event) of a cell's replicas for ``kaplan_meier``: the onset of backward whirl
    where it set in, else the replica's own end time, where it was censored.  A replica stopped
    beyond the model's range (``beyond_model_stop_s``) is what its label says: whirling backward
    over the stretch it stopped on, it switched (at its onset, or where the stretch began)."""
    onset = cell["backward_onset_s"].to_numpy(dtype=float)
    if "beyond_model_stop_s" in cell:
        stopped = cell["beyond_model_stop_s"].to_numpy(dtype=float) > 0.0
        backward = (cell["whirl_direction"].astype(str) == "backward").to_numpy()
        onset = np.where(stopped & backward & np.isnan(onset), cell["win_start_s"].to_numpy(dtype=float), onset)
        onset = np.where(stopped & ~backward, np.nan, onset)
    switched = ~np.isnan(onset)
    return np.where(switched, onset, cell["t_final_s"].to_numpy(dtype=float)), switched


#: How finely the onset rule tells two onsets apart: it is applied at the integrator's steps, and in
#: the last bounces before rolling sets in an onset moves by a few hundredths of a second with them
#: (docs/analysis.md, survival data).
ONSET_RESOLUTION_S = 0.05


def is_one_draw(onsets) -> bool:
    """Whether several onsets all fall within ``ONSET_RESOLUTION_S`` of one another: starts that did
    not spread the outcome beyond what the onset rule resolves, so one draw, not a probability."""
    onsets = np.asarray(onsets, dtype=float)
    return bool(len(onsets) > 1 and np.ptp(onsets) <= ONSET_RESOLUTION_S)


def onset_probability(df: pd.DataFrame, by, t_s: float | None = None, valid_only: bool = False) -> pd.DataFrame:
    """Per cell (the columns ``by``) of an ensemble: the probability that backward whirl has set in
    to stay by ``t_s`` (default: the earliest end of a replica that ran to its cap), from the
    Kaplan-Meier estimate over the cell's replicas, each censored at its own end.

    Returns one row a cell: ``p_backward`` (1 - S(t)), ``p_lower``, ``p_upper`` (the band at t),
    ``wilson_lower``, ``wilson_upper`` (Wilson's interval on the share that switched, exact where
    every replica was followed to t), ``n_replicas``, ``n_switched``, ``t_s``, ``distinct_onsets``
    (how many different onset times the switched replicas had), ``onset_spread_s`` (the latest
    onset minus the earliest), ``one_draw`` (several switched, all within ``ONSET_RESOLUTION_S``
    of one another: the perturbation did not spread the outcome beyond what the onset rule can
    resolve, and the cell is one draw, not a probability) and
    ``valid``, ``in_model_range`` and ``within_rig_limits`` (every replica valid, in the model's range,
    within the rig's strength: what ``untrusted_marks`` reads of a cell).  Cases that did not end ok are left out, and with
    ``valid_only`` so are the replicas the model cannot vouch for (``n_replicas`` counts the rest).
    """
    ok = df[df["_status"].astype(str) == "ok"]
    if valid_only:
        ok = ok[ok["valid"].astype(bool)]
    if len(ok) and ok.groupby(list(by), observed=True, dropna=False).size().max() == 1:
        warnings.warn("onset_probability: every cell has one start, no ensemble: each p_backward is 0 or 1 and its "
                      "interval only says one draw cannot tell (run an [ensemble] of replicas per cell)",
                      stacklevel=2)
    if t_s is None:
        t_s = float(ok["t_final_s"].max())
    rows = []
    for key, cell in ok.groupby(list(by), observed=True, dropna=False):  # NaN: a parameter the cell never reads
        times, switched = cell_survival(cell)
        curve = kaplan_meier(times, switched)
        at = survival_at(curve, t_s)
        n_by = int((switched & (times <= t_s)).sum())
        lo, hi = wilson_interval(n_by, len(cell))
        onsets = np.round(cell["backward_onset_s"].dropna().to_numpy(), 9)
        distinct = len(np.unique(onsets))
        spread = float(np.ptp(onsets)) if len(onsets) else np.nan
        row = dict(zip(by, key if isinstance(key, tuple) else (key,)))
        row.update(p_backward=1.0 - at["survival"], p_lower=1.0 - at["upper"], p_upper=1.0 - at["lower"],
                   wilson_lower=float(lo), wilson_upper=float(hi), n_replicas=len(cell), n_switched=n_by, t_s=t_s,
                   distinct_onsets=distinct, onset_spread_s=spread,
                   one_draw=n_by > 1 and is_one_draw(onsets),
                   **_every_replica(cell))
        rows.append(row)
    return pd.DataFrame(rows)


def _every_replica(cell: pd.DataFrame) -> dict:
    """Whether every replica of a cell is valid, in the model's range and within the rig's strength
    (a flag the map does not have holds)."""
    marks = untrusted_marks(cell)
    return {"valid": not marks["invalid"].any(), "in_model_range": not marks["beyond_model_range"].any(),
            "within_rig_limits": not marks["beyond_rig_strength"].any()}


#: Parameters that place a start, not a cell: an ensemble's replicas differ in them.
_START_FIELDS = ("x0_m", "y0_m", "vx0_m_s", "vy0_m_s", "theta0_rad", "phi0_rad", "phidot0_rad_s")


def map_axes(df: pd.DataFrame, axis: str | None = None) -> list[str]:
    """The columns along which a map's cells differ: the parameters that take more than one value
    (the grid's axes and any parameter a grid fixes differently), then ``grid``, ``initial`` and
    ``replica`` where they do; ``axis`` left out.  The starts' own coordinates are not axes (the
    replicas and initial states say which start a row is)."""
    from .model.params import NAMES

    varying = [name for name in NAMES if name in df and name != axis and name not in _START_FIELDS
               and df[name].nunique(dropna=True) > 1]
    labels = [name for name in ("grid", "initial", "replica") if name in df and df[name].nunique(dropna=True) > 1]
    return varying + labels


def _flag(df: pd.DataFrame, name: str) -> pd.Series:
    """A row flag (``valid``, ``in_model_range``, ``within_rig_limits``) as plain booleans: not judged
    (NA) holds, and so does a flag the frame does not have."""
    if name not in df:
        return pd.Series(True, index=df.index)
    return df[name].astype("boolean").fillna(True).astype(bool)


#: Why a map marks a cell untrusted, in the order its marks are drawn: the columns of ``untrusted_marks``.
UNTRUSTED_MARKS = ("invalid", "beyond_model_range", "beyond_rig_strength")


def untrusted_marks(df: pd.DataFrame) -> pd.DataFrame:
    """Per row, each reason a map marks it untrusted (the columns ``UNTRUSTED_MARKS``):

    * ``invalid``: not valid physics (``valid`` false: see ``invalid_reason``);
    * ``beyond_model_range``: valid, but whirling beyond the planar model's frequency range
      (``in_model_range`` false);
    * ``beyond_rig_strength``: valid, but breaking a limit of the rig's strength
      (``within_rig_limits`` false; not judged, without a material, does not count against it).

    An invalid cell is marked invalid alone: nothing else about it is physics to vouch for.  A
    column a map does not have counts against no row.  ``trusted_cells`` is the rows with no mark."""
    valid = _flag(df, "valid")
    return pd.DataFrame({"invalid": ~valid, "beyond_model_range": valid & ~_flag(df, "in_model_range"),
                         "beyond_rig_strength": valid & ~_flag(df, "within_rig_limits")}, index=df.index)


def trusted_cells(df: pd.DataFrame) -> pd.Series:
    """Per row, whether the cell can be trusted as the rig's: valid physics (``valid``), inside the planar
    model's frequency range (``in_model_range``) and within the rig's strength (``within_rig_limits``:
    false where a limit is broken; not judged, without a material, does not count against it): the rows
    ``untrusted_marks`` marks for no reason.  A column a map does not have does not count against it."""
    return ~untrusted_marks(df).any(axis=1)


def trust_reasons(row) -> list[str]:
    """Why one row (a dict or a Series) is not trusted as the rig's, each reason in words: what
    ``trusted_cells`` asks, empty where it is trusted."""
    reasons = []
    if "valid" in row and not bool(row["valid"]):
        reasons.append(f"INVALID: {row['invalid_reason']}")
    if "in_model_range" in row and not bool(row["in_model_range"]):
        reasons.append(f"beyond the model's range ({row['range_freq_hz']:.0f} Hz > {row['model_max_hz']:.1f} Hz)")
    within = row.get("within_rig_limits", None)  # True, False, or not judged (None, NA)
    if within is not None and not pd.isna(within) and not bool(within):
        reasons.append(f"beyond the rig's strength ({row['rig_limit']})")
    return reasons


def trust_text(row) -> str:
    """The one answer to "can I trust this cell", in words, for every place a user reads it (the
    case figure's title, the page, ``rubmap run``): "trusted", or "NOT TRUSTED: " and each reason
    (``trust_reasons``)."""
    reasons = trust_reasons(row)
    return "NOT TRUSTED: " + "; ".join(reasons) if reasons else "trusted"


def onset(df: pd.DataFrame, axis: str = "mu", where="whirl_direction == 'backward'", by=None) -> pd.DataFrame:
    """Where, along ``axis``, the predicate ``where`` first holds, per combination of the other
    axes ``by`` (default ``map_axes(df, axis)``): the core question of a map, "at which mu does
    backward whirl start, per gap and speed", with whether the map can vouch for the answer.

    ``where`` is a ``DataFrame.eval`` expression, a callable taking the DataFrame, or a boolean
    Series aligned with it.  It is evaluated on every cell, valid or not: dropping the invalid
    cells first (``df[df.valid]``) would move the onset silently to the next valid cell above an
    invalid one.  Instead each row says:

    * ``onset``: the first value of ``axis`` where the predicate holds (NaN: nowhere on the grid);
      ``below``: the value before it (NaN at the grid's first value, or without an onset);
    * ``onset_valid``, ``below_valid``: whether those two cells are valid physics (``valid``);
    * ``trusted``: both cells trusted (``trusted_cells``: valid, inside the planar model's frequency
      range and within the rig's strength), so the onset lies in (below, onset] by the model's own
      account and on a rig that could be there.  An onset at the grid's first value is not trusted
      (it may lie lower); NA where there is no onset;
    * ``at_grid_edge``: the onset is the grid's first value or the one after it, so it lies in the
      grid's first step (or below the grid): its value is the grid's spacing there, not the
      physics' (refine the grid to place it); NA where there is no onset;
    * ``all_trusted``: every cell along the axis is trusted, what a "no onset" rests on;
    * ``monotonic``: the predicate holds at every value above the onset too;
    * ``n_cells``, ``n_invalid``: the cells along the axis, and how many are invalid.

    >>> from engine.analysis import onset
    >>> first = onset(df[df.grid == "constant_speed"], axis="mu", by=["gap_m", "speed_hz"])
    >>> first[first.trusted.fillna(False)].pivot(index="gap_m", columns="speed_hz", values="onset")
    """
    if callable(where):
        holds = where(df)
    elif isinstance(where, str):
        holds = df.eval(where)
    else:
        holds = where
    holds = pd.Series(np.asarray(holds, dtype=bool), index=df.index)
    by = list(map_axes(df, axis) if by is None else by)
    valid = df["valid"].astype(bool) if "valid" in df else pd.Series(True, index=df.index)
    frame = pd.DataFrame({"axis": df[axis].astype(float), "holds": holds, "valid": valid, "trust": trusted_cells(df)})
    for name in by:
        frame[name] = df[name]
    rows = []
    # dropna=False: a parameter a grid's cases never read is missing (NaN), and is still a cell key.
    groups = frame.groupby(by, observed=True, sort=True, dropna=False) if by else [((), frame)]
    for key, cells in groups:
        cells = cells.sort_values("axis")
        values, hold, ok = cells["axis"].to_numpy(), cells["holds"].to_numpy(), cells["valid"].to_numpy()
        trust = cells["trust"].to_numpy()
        row = dict(zip(by, key if isinstance(key, tuple) else (key,)))
        first = int(np.argmax(hold)) if hold.any() else None
        if first is None:
            row.update(onset=np.nan, below=np.nan, onset_valid=False, below_valid=False, trusted=pd.NA,
                       at_grid_edge=pd.NA, monotonic=True)
        else:
            below_ok = bool(ok[first - 1]) if first > 0 else False
            row.update(onset=values[first], below=values[first - 1] if first > 0 else np.nan,
                       onset_valid=bool(ok[first]), below_valid=below_ok,
                       trusted=bool(trust[first]) and first > 0 and bool(trust[first - 1]),
                       at_grid_edge=first <= 1, monotonic=bool(hold[first:].all()))
        row.update(all_trusted=bool(trust.all()), n_cells=len(cells), n_invalid=int((~ok).sum()))
        rows.append(row)
    columns = [*by, "onset", "below", "onset_valid", "below_valid", "trusted", "at_grid_edge", "all_trusted",
               "monotonic", "n_cells", "n_invalid"]
    return pd.DataFrame(rows, columns=columns).astype({"trusted": "boolean", "at_grid_edge": "boolean"})


#: Significant digits a Dataset's coordinates are rounded to (``to_xarray``): a grid's step sum
#: 0.07500000000000001 is selected as the 0.075 a user types.
COORDINATE_DIGITS = 12


def to_xarray(df: pd.DataFrame, grid: str | None = None, dims=None, bookkeeping: bool = False):
    """One sub-grid of a map as an ``xarray.Dataset``: the grid's axes as dimensions (default
    ``map_axes``), every other column a variable over them, each with its ``units`` and
    ``description`` as attributes (the map's own, ``engine.io.parquet.column_info``); parameters the
    grid holds constant are the Dataset's attributes.  The engine's bookkeeping (the ``_`` columns:
    case ids, step counts, runtimes) is left out unless ``bookkeeping``.  Needs xarray
    (``pip install rubmap[xarray]``).

    The coordinates are rounded to ``COORDINATE_DIGITS`` significant digits, so ``.sel(mu=0.075)``
    finds the cells a grid's arithmetic put at 0.07500000000000001; a value between the grid's
    (``speed_hz`` of a geometric axis) is selected with ``.sel(speed_hz=12, method="nearest")``.
    Categorical labels become strings, nullable booleans (``settled``, ``target_reached``) floats
    1 / 0 / NaN.

    >>> ds = to_xarray(df, grid="constant_speed")
    >>> ds["whirl_ratio"].sel(gap_m=0.0009).plot(x="mu", y="speed_hz")

    Raises
    ------
    ValueError
        Without ``grid`` for a map of several sub-grids, or where two rows share the dimensions'
        values (an axis left out of ``dims``).
    ImportError
        Without xarray.
    """
    try:
        import xarray  # noqa: F401  (pandas' DataFrame.to_xarray builds on it)
    except ImportError:
        raise ImportError("engine.analysis.to_xarray needs xarray: pip install \"rubmap[xarray]\"") from None
    from .io.parquet import column_info
    from .model.params import NAMES

    grids = df["grid"].astype(str).unique() if "grid" in df else np.array([])
    if grid is None and len(grids) > 1:
        raise ValueError(f"the map has {len(grids)} sub-grids ({', '.join(grids)}): give grid=")
    part = df[df["grid"].astype(str) == grid] if grid is not None else df
    if not len(part):
        raise ValueError(f"no rows of grid {grid!r} (the map's grids: {', '.join(grids)})")
    dims = list(map_axes(part) if dims is None else dims)
    twins = part.duplicated(dims)
    if twins.any():
        raise ValueError(f"{int(twins.sum())} rows share their values of {dims}: give every axis that varies in dims=")
    info = column_info()
    constant = {name: part[name].iloc[0] for name in NAMES if name in part and name not in dims
                and part[name].nunique(dropna=False) == 1}
    hidden = [] if bookkeeping else [c for c in part.columns if str(c).startswith("_")]
    frame = part.drop(columns=[c for c in (*constant, "grid", *hidden) if c in part])
    for name in dims:
        if pd.api.types.is_float_dtype(frame[name]):
            frame[name] = frame[name].map(lambda v: float(f"{v:.{COORDINATE_DIGITS}g}"))
    for name in frame.columns:
        if isinstance(frame[name].dtype, pd.CategoricalDtype):
            frame[name] = frame[name].astype(str)
        elif str(frame[name].dtype) == "boolean":
            frame[name] = frame[name].astype("Float64").astype(float)
    ds = frame.set_index(dims).to_xarray()
    for name in [*ds.data_vars, *ds.coords]:
        unit, doc = info.get(str(name), ("", ""))
        ds[name].attrs.update(units=unit, description=doc)
    ds.attrs.update({name: (str(value) if not isinstance(value, (int, float, np.number)) else value)
                     for name, value in constant.items() if not pd.isna(value)})
    if grid is not None:
        ds.attrs["grid"] = grid
    return ds


#: The columns that place a cell on a map: the same cell in two sweeps of the same grids.
CELL_KEYS = ("grid", "initial", "mu", "gap_m", "speed_hz", "torque_scale")


def paired_cells(a: pd.DataFrame, b: pd.DataFrame) -> pd.DataFrame:
    """The cells two sweeps share (same grid, start and axis values; replica 0), with each one's
    regime and whether both are valid, in the model's range and within the rig's strength (the
    columns ``untrusted_marks`` reads: a cell untrusted in either map is untrusted in the pair).

    Raises
    ------
    ValueError
        If the two have no cell in common.
    """
    keys = [k for k in CELL_KEYS if k in a.columns and k in b.columns]
    flags = [f for f in ("valid", "in_model_range", "within_rig_limits") if f in a.columns and f in b.columns]
    pick = [*keys, "regime", *flags]
    left = a[a["replica"] == 0][pick].astype({"grid": str, "initial": str})
    right = b[b["replica"] == 0][pick].astype({"grid": str, "initial": str})
    pairs = left.merge(right, on=keys, suffixes=("_a", "_b"))
    if pairs.empty:
        raise ValueError("the two sweeps have no cell in common (the same grid names and axis values)")
    for flag in flags:  # not judged (NA) counts against neither, as in untrusted_marks
        pairs[flag] = _flag(pairs, f"{flag}_a") & _flag(pairs, f"{flag}_b")
        pairs.drop(columns=[f"{flag}_a", f"{flag}_b"], inplace=True)
    return pairs


def naive_share(time_s, event, t_s: float) -> float:
    """The share of replicas whose event was seen by ``t_s``, replicas censored earlier counted as
    not switched: what the maps used before, biased low where follow-up is unequal."""
    t = np.asarray(time_s, dtype=float)
    d = np.asarray(event, dtype=bool)
    return float((d & (t <= t_s)).sum() / len(t)) if len(t) else math.nan


# --------------------------------------------------------------------------- a map in sentences

#: The share of valid cells a flagship map is held to, and of cells inside the model's frequency range.
VALID_TARGET = 0.95
IN_RANGE_TARGET = 0.90
#: The dry experiment's cell (``engine.rig``'s dry measurement), at constant speed.
DRY_CELL = {"speed_hz": rig.DRY_SPEED_HZ, "gap_m": rig.DRY_GAP_M, "mu": rig.DRY_MU}


def reproduces_dry_whip(row) -> bool:
    """Whether a case (a row, or a dict from ``engine.simulate``) whirls as the rig did dry: backward and
    slipping, valid, inside the model's range, at the measured 23 Hz (``engine.rig.near_the_dry_whip``)."""
    return bool(str(row["regime"]) == "backward_slipping" and row["valid"] and row["in_model_range"]
                and rig.near_the_dry_whip(float(row["whirl_freq_hz"])))


def _dry_cell(df: pd.DataFrame):
    """The dry experiment's cell of a map's constant-speed cells, or None."""
    if not all(name in df for name in DRY_CELL):
        return None
    at = np.ones(len(df), dtype=bool)
    for name, value in DRY_CELL.items():
        at &= np.isclose(df[name].astype(float), value, rtol=1e-9, atol=0.0)
    rows = df[at & (df["drive"].astype(str) == "constant_speed")]
    return rows.iloc[0] if len(rows) else None


def _contact_departure(df: pd.DataFrame):
    """Where a map's K_c is the rig's line contact in series with its ring (``engine.rig``, at its ring's
    width): (K_c, the reference force, the largest force, the largest departure of the force-dependent
    value from K_c over the map's forces); None for another contact."""
    if "K_c" not in df or df["K_c"].nunique() != 1 or "contact_width_m" not in df:
        return None
    k_c, width = float(df["K_c"].iloc[0]), float(df["contact_width_m"].iloc[0])
    if not (width <= rig.DISK_THICKNESS_M and math.isclose(k_c, rig.contact_stiffness(ring_width_m=width),
                                                           rel_tol=1e-9)):
        return None
    forces = pd.concat([df["fn_max_n"], df["fn_mean_n"]]).astype(float)
    forces = forces[forces > 0]
    if forces.empty:
        return None
    lo, hi = float(forces.min()), float(forces.max())
    departure = max(abs(rig.contact_stiffness(f, ring_width_m=width) / k_c - 1.0) for f in (lo, hi))
    return k_c, rig.REFERENCE_FORCE_N, hi, departure


def onset_table(df: pd.DataFrame) -> pd.DataFrame | None:
    """Where backward whirl sets in along mu at constant speed: ``onset`` per gap and speed, its
    ``trusted`` and the cell below it; None without a constant-speed grid along mu."""
    constant = df[(df["drive"].astype(str) == "constant_speed") & (df["replica"] == 0)]
    if constant.empty or not {"mu", "gap_m", "speed_hz"} <= set(constant.columns) or constant["mu"].nunique() < 2:
        return None
    return onset(constant, axis="mu", where="whirl_direction == 'backward'", by=["gap_m", "speed_hz"])


def map_summary(df: pd.DataFrame) -> dict:
    """What a map holds, counted: cells, valid ones and why the rest are not, the planar model's
    frequency range, the rig's strength, backward whirl and the dry experiment's cell, the drive's
    torque against the paper's motor, run-up outcomes and forward rub (replica 0 only)."""
    df = df[df["replica"] == 0]
    regime = df["regime"].astype(str)
    rolling = regime == "backward_rolling"
    backward = df["whirl_direction"].astype(str) == "backward"
    runups = df[df["drive"].astype(str) == "motor"]
    constant = df[df["drive"].astype(str) == "constant_speed"]
    rub_exists = constant["pred_fwd_rub_radius_m"].notna()
    rub_stable = rub_exists & (constant["pred_fwd_rub_growth_per_s"] < 0)
    out_rolling = df[rolling & ~df["in_model_range"].astype(bool)]
    within = df["within_rig_limits"].astype("boolean") if "within_rig_limits" in df else pd.Series(pd.NA, index=df.index,
                                                                                                      dtype="boolean")
    ratio = constant["drive_torque_ratio"].astype(float) if "drive_torque_ratio" in constant else pd.Series(dtype=float)
    back_ratio = ratio[backward.reindex(ratio.index, fill_value=False)]
    return {
        "n": len(df),
        "valid": int(df["valid"].sum()),
        "reasons": {k: int(v) for k, v in df["invalid_reason"].astype(str).value_counts().items() if k != "none"},
        "rolling": int(rolling.sum()),
        "rolling_valid": int((rolling & df["valid"]).sum()),
        "in_range": int(df["in_model_range"].sum()),
        "rolling_in_range": int((rolling & df["in_model_range"]).sum()),
        "model_max_hz": float(df["model_max_hz"].median()),
        "model_max_lo_hz": float(df["model_max_hz"].min()),
        "model_max_hi_hz": float(df["model_max_hz"].max()),
        "rolling_whirl_ratio": float(df.loc[rolling, "whirl_ratio"].abs().median()) if rolling.any() else math.nan,
        "rolling_out_min_speed_hz": float(out_rolling["speed_mean_hz"].min()) if len(out_rolling) else math.nan,
        "judged": int(within.notna().sum()),
        "within": int(within.fillna(False).sum()),
        "limits": ({k: int(v) for k, v in df["rig_limit"].astype(str).value_counts().items()
                    if k not in ("none", "not_judged")} if "rig_limit" in df else {}),
        "trusted": int(trusted_cells(df).sum()),
        "backward": int(backward.sum()),
        "slipping": int((regime == "backward_slipping").sum()),
        "backward_whirl_hz": (float(df.loc[backward, "whirl_freq_hz"].min()), float(df.loc[backward, "whirl_freq_hz"].max()))
        if backward.any() else (math.nan, math.nan),
        "dry": _dry_cell(df),
        "contact": _contact_departure(df),
        "constant": len(constant),
        "torque_over": int((ratio > 1.0).sum()),
        "torque_ratio_max": float(ratio.max()) if len(ratio) else math.nan,
        "torque_ratio_backward": (float(back_ratio.min()), float(back_ratio.median())) if len(back_ratio) else None,
        "torque_over_backward": int((back_ratio > 1.0).sum()),
        "runups": len(runups),
        "outcomes": {k: int(v) for k, v in runups["runup_outcome"].astype(str).value_counts().items()},
        "forward_rub": int((regime == "forward_rub").sum()),
        "fixed_ring": int((constant["ring"].astype(str) == "fixed").sum()) if "ring" in constant else len(constant),
        "fwd_rub_exists": int(rub_exists.sum()),
        "fwd_rub_stable": int(rub_stable.sum()),
        "fwd_rub_stable_mu_max": float(constant.loc[rub_stable, "mu"].max()) if rub_stable.any() else math.nan,
        "fwd_rub_mu_limit": float(constant.loc[rub_exists, "pred_fwd_rub_mu_max"].median()) if rub_exists.any()
        else math.nan,
    }


def _share(k: int, n: int) -> str:
    return f"{k} of {n} ({k / n:.1%})" if n else "0 of 0"


def _cells(n: int) -> str:
    return f"{n} cell" if n == 1 else f"{n} cells"


def _span(lo: float, hi: float, fmt: str) -> str:
    return f"{lo:{fmt}}" if f"{lo:{fmt}}" == f"{hi:{fmt}}" else f"{lo:{fmt}} to {hi:{fmt}}"


def _verdict(k: int, n: int, target: float) -> str:
    return "met" if n and k / n >= target else "not met"


def _range_sentence(s: dict) -> str:
    limit = (f"{s['model_max_hz']:.1f} Hz" if math.isclose(s["model_max_lo_hz"], s["model_max_hi_hz"], rel_tol=1e-3)
             else f"{s['model_max_lo_hz']:.1f}-{s['model_max_hi_hz']:.1f} Hz, the shaft and disk's coupled mode at each "
                  "cell's spin and whirl")
    rolling = (f"{_share(s['rolling_in_range'], s['rolling'])} of the backward-rolling ones" if s["rolling"]
               else "and no cell rolls backward")
    return (f"Inside the planar model's frequency range (model_max_hz = {limit}): {_share(s['in_range'], s['n'])} of the "
            f"cells (the target of {IN_RANGE_TARGET:.0%}: {_verdict(s['in_range'], s['n'], IN_RANGE_TARGET)}), {rolling}.")


def _broken(s: dict) -> str:
    """' (beyond it: 237 shaft torsion, ...)', or '' where no limit is broken."""
    broken = ", ".join(f"{v} {k.replace('_', ' ')}" for k, v in sorted(s["limits"].items(), key=lambda kv: -kv[1]))
    return f" (beyond it: {broken})" if broken else ""


def _limits_sentence(s: dict) -> str:
    if not s["judged"]:
        return "The rig's strength is not judged (material = none)."
    return (f"Within the rig's strength (the shaft's torsional shear and bending, the contact's peak pressure, against "
            f"the steel's yield): {_share(s['within'], s['judged'])} of the judged cells"
            + (_broken(s) + "." if s["limits"] else "; none beyond it.")
            + f" Trusted (valid, in range and within the rig's strength): {_share(s['trusted'], s['n'])}.")


def _dry_sentence(s: dict) -> str | None:
    dry = s["dry"]
    if dry is None:
        return None
    whips = reproduces_dry_whip(dry)
    return (f"The dry experiment's cell (12 Hz, 0.9 mm, mu 0.3, from rest) is {str(dry['regime']).replace('_', ' ')} at "
            f"{float(dry['whirl_freq_hz']):.1f} Hz (slip ratio {float(dry['slip_ratio']):.3f}), "
            f"{'valid' if dry['valid'] else 'not valid'}, {'in' if dry['in_model_range'] else 'beyond'} the model's "
            f"range: {'as' if whips else 'not as'} the rig whirled (backward, slipping, 23 +- 2 Hz).")


def _torque_sentence(s: dict) -> str | None:
    if not s["constant"] or not math.isfinite(s["torque_ratio_max"]):
        return None
    said = (f"Drive torque (the window's largest, over the paper's motor curve at the set speed): "
            f"{_share(s['torque_over'], s['constant'])} constant-speed cells took more than the paper's motor gives "
            f"there, up to {s['torque_ratio_max']:.3g} times")
    if s["torque_ratio_backward"] is not None:
        lo, median = s["torque_ratio_backward"]
        said += (f"; {s['torque_over_backward']} of the {s['backward']} backward-whirling ones, at "
                 f"{_span(lo, s['torque_ratio_max'], '.3g')} times (median {median:.3g})")
    return said + ": an ideal speed source held them, as the rig's inverter held its dry whip at 12 Hz."


def onset_lines(df: pd.DataFrame) -> list[str]:
    """The onset of backward whirl along mu, per gap (rows) and speed (columns), as a Markdown table: the
    onset mu, '-' where none sets in up to the grid's largest mu, '*' where it is not trusted."""
    table = onset_table(df)
    if table is None:
        return []
    speeds = sorted(table["speed_hz"].unique())
    lines = ["| gap (mm) \\ speed (Hz) | " + " | ".join(f"{v:.3g}" for v in speeds) + " |",
             "|---|" + "---|" * len(speeds)]
    for gap, rows in table.groupby("gap_m"):
        cells = rows.set_index("speed_hz")
        entries = []
        for speed in speeds:
            row = cells.loc[speed]
            none = math.isnan(row["onset"])  # then the absence is as trusted as every cell along mu
            value = "-" if none else f"{row['onset']:g}"
            entries.append(value + ("" if (row["all_trusted"] if none else row["trusted"]) else "*"))
        lines.append(f"| {gap * 1e3:g} | " + " | ".join(entries) + " |")
    onsets = table[table["onset"].notna()]
    edge = int(onsets["at_grid_edge"].astype(bool).sum())
    return [f"Backward whirl sets in along mu at constant speed ({len(onsets)} of the "
            f"{len(table)} gap and speed pairs, {int(onsets['trusted'].astype(bool).sum())} of those onsets trusted: the "
            "onset cell and the one below it valid, in range and within the rig's strength; "
            f"{edge} of them in the grid's first step of mu (at_grid_edge), where the grid's spacing, not the physics, "
            "sets the value; '-': none up to the grid's largest mu, '*': not trusted, an onset at the grid's first mu "
            "among them):", "", *lines]


def comparison(a: pd.DataFrame, b: pd.DataFrame) -> dict:
    """Two maps of the same grids, cell by cell: per grid the cells they share and how many differ in
    regime, and the commonest changes of regime (``a``'s to ``b``'s)."""
    pairs = paired_cells(a, b)
    per_grid = {str(g): (len(rows), int((rows["regime_a"] != rows["regime_b"]).sum()))
                for g, rows in pairs.groupby("grid", observed=True)}
    changed = pairs[pairs["regime_a"] != pairs["regime_b"]]
    moves = changed.groupby(["regime_a", "regime_b"], observed=True).size().sort_values(ascending=False)
    return {"per_grid": per_grid, "moves": [(str(x), str(y), int(n)) for (x, y), n in moves.head(3).items()]}


def summary_lines(name: str, s: dict, others=()) -> list[str]:
    """Sentences about a map, each computed from ``map_summary``; ``others``: (name, summary, comparison)
    of maps of the same grids (``comparison`` of the other map to this one)."""
    lines = [f"`{name}`: {s['n']} cells."]
    reasons = ", ".join(f"{v} {k}" for k, v in sorted(s["reasons"].items(), key=lambda kv: -kv[1])) or "none"
    lines.append(f"Valid physics: {_share(s['valid'], s['n'])} (the target of {VALID_TARGET:.0%}: "
                 f"{_verdict(s['valid'], s['n'], VALID_TARGET)}); invalid: {reasons}.")
    if s["rolling"]:
        lines.append(f"Backward rolling: {s['rolling']} cells, {_share(s['rolling_valid'], s['rolling'])} valid.")
    lines.append(_range_sentence(s))
    if s["rolling"] and s["rolling_in_range"] < 0.5 * s["rolling"]:
        lines.append(f"Most backward-rolling cells whirl beyond that range: rolling whirls at about R_d / gap times "
                     f"the spin (a median |whirl ratio| of {s['rolling_whirl_ratio']:.1f} here), so from a spin of "
                     f"{s['rolling_out_min_speed_hz']:.2f} Hz on, backward rolling on this rig lies beyond what the "
                     f"planar model represents: those cells are the equations' physics, not the rig's.")
    lines.append(_limits_sentence(s))
    if s["backward"]:
        lo, hi = s["backward_whirl_hz"]
        lines.append(f"Backward whirl: {_cells(s['backward'])}, {s['slipping']} of them slipping (dry whip) and "
                     f"{s['rolling']} rolling, at {_span(lo, hi, '.1f')} Hz.")
    for line in (_dry_sentence(s), _torque_sentence(s)):
        if line:
            lines.append(line)
    if s["contact"] is not None:
        k_c, force, top, departure = s["contact"]
        lines.append(f"The contact stiffness K_c = {k_c:.3g} N/m is the rig's line contact in series with its ring's "
                     f"wall at {force:g} N (engine.rig); over the map's contact forces, up to {top:.3g} N, the "
                     f"force-dependent value departs from it by at most {departure:.2%}.")
    if s["runups"]:
        o = s["outcomes"]
        beyond = (f", {o['beyond_model']} stopped beyond the model's frequency range on the way (beyond_model)"
                  if o.get("beyond_model") else "")
        lines.append(f"Run-ups: {s['runups']}; {o.get('reached', 0)} reached their speed target, {o.get('held', 0)} "
                     f"were held below it by rub (valid), {o.get('short', 0)} ended short on their cap (invalid)"
                     f"{beyond}.")
    if not s["fixed_ring"]:
        lines.append(f"Forward full rub: {s['forward_rub']} cells (its closed form, pred_fwd_rub_*, is for a fixed ring).")
        return lines + _comparison_lines(others)
    where = ""
    if s["fwd_rub_stable"]:
        where = (f" (at mu = 0 only: its friction limit, pred_fwd_rub_mu_max, is {s['fwd_rub_mu_limit']:.2g} in the "
                 f"median cell)" if s["fwd_rub_stable_mu_max"] == 0.0 else f" (at mu up to {s['fwd_rub_stable_mu_max']:g})")
    why = (f"the forward-rub state exists in {s['fwd_rub_exists']} constant-speed cells and is stable in "
           f"{s['fwd_rub_stable']} of them{where}")
    lines.append(f"Forward full rub: {s['forward_rub']} cells; {why}."
                 + (" Started from rest, no cell settles onto it within its run." if not s["forward_rub"] else ""))
    return lines + _comparison_lines(others)


def _comparison_lines(others) -> list[str]:
    lines = []
    for other_name, o, compared in others:
        grids = "; ".join(f"{grid} {differ} of {shared}" for grid, (shared, differ) in compared["per_grid"].items())
        moves = ", ".join(f"{n} {x.replace('_', ' ')} there are {y.replace('_', ' ')} here"
                          for x, y, n in compared["moves"])
        lines.append(f"Against `{other_name}`, the cells that differ in regime, per grid: {grids}"
                     + (f" (the most: {moves})" if moves else "") + f". There {_share(o['valid'], o['n'])} cells are "
                     f"valid, {_share(o['in_range'], o['n'])} in the model's range, "
                     + (f"{_share(o['within'], o['judged'])} within the rig's strength" + _broken(o) if o["judged"]
                        else "the rig's strength not judged")
                     + (f", and {o['rolling']} roll backward, {o['rolling'] - o['rolling_in_range']} of them beyond "
                        "the model's range." if o["rolling"] else ", and none rolls backward."))
    return lines


def main(argv=None) -> int:
    """``python -m engine.analysis DIR [--compare OTHER ...] [--write FILE]``: a map's summary, computed."""
    import argparse
    import sys
    from pathlib import Path

    argv = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(prog="python -m engine.analysis", description=main.__doc__)
    parser.add_argument("sweep")
    parser.add_argument("--compare", metavar="OTHER", action="append", default=[],
                        help="another map of the same grids (may be given more than once)")
    parser.add_argument("--write", metavar="FILE", help="write the summary as Markdown to FILE")
    args = parser.parse_args(argv)
    from .io.report import read_map

    df = read_map(args.sweep)
    others = []
    for other in args.compare:
        odf = read_map(other)
        others.append((Path(other).name, map_summary(odf), comparison(odf, df)))
    lines = summary_lines(Path(args.sweep).name, map_summary(df), others)
    onsets = onset_lines(df)
    text = "\n".join(lines) + "\n"
    if args.write:
        Path(args.write).write_text(f"# The map `{Path(args.sweep).name}`, counted\n\nGenerated by `python -m "
                                    f"engine.analysis {' '.join(argv)}`; every number below is computed "
                                    f"from the map.\n\n" + "\n\n".join(lines) + "\n"
                                    + ("\n" + "\n".join(onsets) + "\n" if onsets else ""))
    print(text, end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

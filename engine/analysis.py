"""Statistics of a map's cells: survival of the wait for backward whirl, and binomial intervals.

An ensemble's replicas each wait for backward whirl to set in (``backward_onset_s``), and a
replica that stops first (a run-up on its speed target, a diverged case, the end of the run) is
censored at its own end time (``t_final_s``).  The share that switched by the end is then biased
wherever the replicas stop at different times; the Kaplan-Meier product-limit estimator is not
(any survival-analysis text, e.g. Klein & Moeschberger, *Survival Analysis*, 2003, ch. 4).
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd

#: The normal quantile of a two-sided 95 % interval.
Z_95 = 1.959963984540054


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


def onset_probability(df: pd.DataFrame, by, t_s: float | None = None) -> pd.DataFrame:
    """Per cell (the columns ``by``) of an ensemble: the probability that backward whirl has set in
    to stay by ``t_s`` (default: the earliest end of a replica that ran to its cap), from the
    Kaplan-Meier estimate over the cell's replicas, each censored at its own end.

    Returns one row a cell: ``p_backward`` (1 - S(t)), ``p_lower``, ``p_upper`` (the band at t),
    ``wilson_lower``, ``wilson_upper`` (Wilson's interval on the share that switched, exact where
    every replica was followed to t), ``n_replicas``, ``n_switched``, ``t_s``, ``distinct_onsets``
    (how many different onset times the switched replicas had: 1 with several switched means the
    perturbation did not spread the outcome, and the cell is one draw), ``one_draw`` and
    ``valid`` (every replica valid).  Cases that did not end ok are left out.
    """
    ok = df[df["_status"].astype(str) == "ok"]
    if t_s is None:
        t_s = float(ok["t_final_s"].max())
    rows = []
    for key, cell in ok.groupby(list(by), observed=True):
        switched = cell["backward_onset_s"].notna().to_numpy()
        times = np.where(switched, cell["backward_onset_s"], cell["t_final_s"])
        curve = kaplan_meier(times, switched)
        at = survival_at(curve, t_s)
        n_by = int((switched & (times <= t_s)).sum())
        lo, hi = wilson_interval(n_by, len(cell))
        onsets = np.round(cell["backward_onset_s"].dropna().to_numpy(), 9)
        distinct = len(np.unique(onsets))
        row = dict(zip(by, key if isinstance(key, tuple) else (key,)))
        row.update(p_backward=1.0 - at["survival"], p_lower=1.0 - at["upper"], p_upper=1.0 - at["lower"],
                   wilson_lower=float(lo), wilson_upper=float(hi), n_replicas=len(cell), n_switched=n_by, t_s=t_s,
                   distinct_onsets=distinct, one_draw=bool(len(cell) > 1 and n_by > 1 and distinct == 1),
                   valid=bool(cell["valid"].astype(bool).all()) if "valid" in cell else True)
        rows.append(row)
    return pd.DataFrame(rows)


def naive_share(time_s, event, t_s: float) -> float:
    """The share of replicas whose event was seen by ``t_s``, replicas censored earlier counted as
    not switched: what the maps used before, biased low where follow-up is unequal."""
    t = np.asarray(time_s, dtype=float)
    d = np.asarray(event, dtype=bool)
    return float((d & (t <= t_s)).sum() / len(t)) if len(t) else math.nan

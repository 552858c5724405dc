"""``engine.simulate``: one case in, one dict of metrics out."""
from __future__ import annotations

import math
import time

import numpy as np

from .cases import (
    check_run_up_target,
    refuse_stop_without_range,
    critical_speed_hz,
    param_vector,
    refuse_ignored,
    resolve_params,
    resolve_settings,
    settings_vector,
)
from .core import DERIVED_CHANNELS, derived_channels, record_width, run_case, state_length
from .integrator.settings import SETTING_NAMES
from .integrator.status import STATUS_NAMES
from .metrics.classify import NULLABLE_LABELS, check_thresholds, classify, derived_columns
from .metrics.online import FLAG_METRICS, METRIC_NAMES, N_METRICS
from .metrics.predict import predicted_columns
from .model.params import MEMORY_NAMES
from .model.rotor import DRIVES, DRIVE_MOTOR, P_RING
from .model.state import STATE_NAMES
from .model.stator.registry import stator_of

DRIVE_NAMES = {float(code): name for name, code in DRIVES.items()}
#: The most trajectory samples ``simulate(record=...)`` keeps: 10 million (0.8 GiB with the time and the contact law's memory).
MAX_RECORD_SAMPLES = 10_000_000



def split_settings(kwargs: dict) -> tuple[dict, dict]:
    """Separate run settings from model parameters in one keyword dict."""
    settings = {k: v for k, v in kwargs.items() if k in SETTING_NAMES}
    params = {k: v for k, v in kwargs.items() if k not in SETTING_NAMES}
    return params, settings


def _flag(value: float) -> bool | None:
    """A kernel flag (1 / 0 / NaN: not judged) as the row gives it, True / False / None: the map's
    nullable boolean, in plain Python."""
    return None if np.isnan(value) else bool(value == 1.0)


def metrics_row(P: np.ndarray, OUT: np.ndarray, status: np.ndarray, thresholds=None) -> list[dict]:
    """Metrics, derived ratios and labels of a block, one dict per case."""
    derived = derived_columns(P, OUT)
    labels = classify(P, OUT, status, thresholds, derived)
    derived = {**derived, **predicted_columns(P, OUT, status, labels["regime"])}
    rows = []
    for i in range(OUT.shape[0]):
        row = {"status": STATUS_NAMES[int(status[i])]}
        row.update({name: _flag(OUT[i, j]) if name in FLAG_METRICS else float(OUT[i, j])
                    for j, name in enumerate(METRIC_NAMES)})
        row.update({name: (bool(v[i]) if v.dtype == bool else float(v[i])) for name, v in derived.items()})
        row.update({name: (_flag(v[i]) if name in NULLABLE_LABELS else bool(v[i]) if v.dtype == bool else v[i])
                    for name, v in labels.items()})
        rows.append(row)
    return rows


def simulate(*, record: float | None = None, thresholds: dict | None = None, **kwargs):
    """Simulate one case and return its metrics.

    Parameters
    ----------
    record : float, optional
        Also return the trajectory sampled every ``record`` seconds (on the integrator's own dense
        output where it has one, BDF's; on the step's cubic Hermite curve otherwise).
    rig : str, optional
        ``"paper"``: the paper's test rig as built (``engine.rig``: the experiment's unbalance, the
        ring on its support, the contact's stiffness), under any parameter given by name; with
        ``ring_width_mm``, a ring of that width.
    thresholds : dict, optional
        Classification thresholds (``engine.metrics.classify.THRESHOLDS``).
    **kwargs
        Model parameters by name (``engine.model.params.FIELDS``: ``mu``, ``gap_mm`` or
        ``gap_m``, ``speed_hz``, ``torque_scale``, ``drive="motor"``,
        ``contact_model="paper"``, ``zeta_b`` ...) and run settings
        (``engine.integrator.settings.SETTINGS``: ``t_end_s``, ``rtol`` ...).  Anything
        not given takes the paper's value.

    Returns
    -------
    dict, or (dict, pandas.DataFrame) with ``record``
        Metrics with unit suffixes, ``status``, the labels ``regime``,
        ``whirl_direction`` and ``contact_regime``, and ``runtime_s``.  The trajectory
        has a ``t_s`` column, the state and ``engine.core.DERIVED_CHANNELS``.

    Raises
    ------
    ValueError
        On an unknown name, an impossible value, a bad threshold or a trajectory of more
        than ``MAX_RECORD_SAMPLES`` samples; the message names the name and the value.
    """
    params, settings = split_settings(kwargs)
    if thresholds is not None:
        check_thresholds(thresholds)
    resolved = resolve_params(params)
    refuse_ignored(params, resolved)
    p = param_vector(resolved)
    run_settings = resolve_settings(settings)
    s = settings_vector(run_settings)
    for target in ("stop_speed_ratio", "stop_speed_hz", "hold_s"):
        if resolved["drive"] != DRIVE_MOTOR and s[SETTING_NAMES.index(target)] > 0:
            raise ValueError(f"setting {target!r} is for motor run-ups; the {DRIVE_NAMES[resolved['drive']]} drive "
                             "holds its speed_hz")
    check_run_up_target(run_settings, critical_speed_hz(resolved))
    refuse_stop_without_range(run_settings, {resolved["ring"]}, thresholds or {})
    if record is not None and (isinstance(record, bool) or not isinstance(record, (int, float))
                               or not math.isfinite(record) or not record > 0):
        raise ValueError(f"record must be a positive sampling interval in seconds, got {record!r}")
    span_s = run_settings["t_end_s"] + run_settings["hold_s"]  # a held run-up runs on for its hold
    n_rec = int(math.floor(span_s / record)) + 1 if record else 0
    if n_rec > MAX_RECORD_SAMPLES:
        raise ValueError(f"record={record!r} s over {span_s!r} s (t_end_s and hold_s) is {n_rec:,} "
                         f"samples ({n_rec * (record_width(p) + 1) * 8 / 2**30:.1f} GiB), more than {MAX_RECORD_SAMPLES:,}: "
                         f"sample less often or simulate less time")
    rec_t = np.zeros(n_rec)
    rec_y = np.zeros((n_rec, record_width(p)))
    out = np.zeros(N_METRICS)
    start = time.perf_counter()
    status, n_done = run_case(p, s, out, float(record or 0.0), rec_t, rec_y)
    runtime = time.perf_counter() - start
    row = metrics_row(p[None, :], out[None, :], np.array([status]), thresholds)[0]
    row["runtime_s"] = runtime
    if not record:
        return row
    import pandas as pd

    extra = np.zeros((n_done, len(DERIVED_CHANNELS)))
    n_state = state_length(p)
    derived_channels(rec_y[:n_done], n_state, p, extra)
    names = STATE_NAMES + tuple(name for name, _ in stator_of(p[P_RING]).STATE)
    traj = pd.DataFrame(rec_y[:n_done], columns=names + MEMORY_NAMES)
    traj.insert(0, "t_s", rec_t[:n_done])
    for j, name in enumerate(DERIVED_CHANNELS):
        traj[name] = extra[:, j]
    return row, traj

"""Each rule a map cell is judged by, one at a time, on one real row: a validity rule, a term of the
frequency range, a rig limit.  Every test changes the single metric its rule reads, on the row of a
case the rules all pass, and asserts that this rule alone turns the verdict, so dropping that rule
(or that term) fails that test and no other.  The random and simulated tests elsewhere stay as a
second net."""
import functools

import numpy as np
import pytest

from engine.cases import param_vector, resolve_params, resolve_settings, settings_vector
from engine.core import run_case
from engine.integrator.status import DIVERGED, MAX_STEPS, OK
from engine.metrics.classify import classify, derived_columns
from engine.metrics.online import METRIC_NAMES, N_METRICS
from engine.model.params import NAMES

#: A rig case (its ring flexible, its steel judged) that passes every rule: it whirls forward at
#: the spin, within the range, without contact.
CASE = dict(rig="paper", mu=0.1, gap_mm=2.0, speed_hz=6.0)


def M(name: str) -> int:
    return METRIC_NAMES.index(name)


def P_(name: str) -> int:
    return NAMES.index(name)


@functools.cache
def _row(**changes) -> tuple[np.ndarray, np.ndarray, int]:
    p = param_vector(resolve_params({**CASE, **changes}))
    s = settings_vector(resolve_settings({"t_end_s": 1.0}))
    out = np.zeros(N_METRICS)
    status, _ = run_case(p, s, out, 0.0, np.empty(0), np.empty((0, 12)))
    return p, out, int(status)


def judge(P, OUT, status=OK, **thresholds):
    labels = classify(P[None, :], OUT[None, :], np.array([status]), thresholds or None)
    derived = derived_columns(P[None, :], OUT[None, :])
    return {k: (v[0] if np.ndim(v) else v) for k, v in {**labels, **derived}.items()}


def base():
    p, out, status = _row()
    assert status == OK
    return p.copy(), out.copy()


def test_the_base_row_passes_every_rule():
    p, out = base()
    row = judge(p, out)
    assert row["valid"] and row["invalid_reason"] == "none"
    assert row["in_model_range"] and row["within_rig_limits"] == 1.0 and row["rig_limit"] == "none"
    assert row["contact_regime"] == "no_contact" and np.isfinite(row["model_max_hz"])


# --------------------------------------------------------------------------- validity


def test_penetration_past_the_flag_is_invalid():
    p, out = base()
    gap = p[P_("gap_m")]
    out[M("win_pen_max_m")] = 0.49 * gap
    assert judge(p, out)["invalid_reason"] == "none"
    out[M("win_pen_max_m")] = 0.51 * gap
    row = judge(p, out)
    assert not row["valid"] and row["invalid_reason"] == "penetration" and row["pen_exceeded"]


def test_a_case_that_did_not_end_ok_is_judged_on_the_whole_runs_penetration():
    p, out = base()
    out[M("pen_max_m")] = 0.51 * p[P_("gap_m")]
    assert judge(p, out)["invalid_reason"] == "none"  # ok: its window's, which is within
    row = judge(p, out, status=DIVERGED)
    assert row["invalid_reason"] == "penetration" and row["regime"] == "diverged"


def test_a_diverged_case_is_a_valid_result():
    p, out = base()
    row = judge(p, out, status=DIVERGED)
    assert row["valid"] and row["regime"] == "diverged"


def test_the_rings_travel_bounds_it():
    p, out = base()
    travel = p[P_("ring_travel_m")]
    out[M("ring_amp_max_m")] = travel
    assert judge(p, out)["invalid_reason"] == "none"
    out[M("ring_amp_max_m")] = 1.01 * travel
    row = judge(p, out)
    assert not row["valid"] and row["invalid_reason"] == "ring_travel"


def test_a_case_not_settled_when_its_window_opened_is_invalid():
    p, out = base()
    out[M("settled")], out[M("t_settled_s")] = 1.0, out[M("win_start_s")]
    assert judge(p, out)["invalid_reason"] == "none"
    out[M("t_settled_s")] = out[M("win_start_s")] + 0.01
    assert judge(p, out)["invalid_reason"] == "not_settled"
    out[M("settled")] = 0.0
    assert judge(p, out)["invalid_reason"] == "not_settled"


def test_a_run_up_short_of_its_target_and_still_climbing_is_invalid():
    p, out = base()
    p[P_("drive")] = 0.0  # a run-up
    out[M("target_reached")] = 1.0
    assert judge(p, out)["runup_outcome"] == "reached" and judge(p, out)["valid"]
    out[M("target_reached")], out[M("speed_trend_hz_s")] = 0.0, 0.0
    assert judge(p, out)["runup_outcome"] == "held" and judge(p, out)["valid"]
    out[M("speed_trend_hz_s")] = 1e3
    row = judge(p, out)
    assert row["runup_outcome"] == "short" and row["invalid_reason"] == "short" and not row["valid"]


def test_a_failed_solver_is_invalid_and_has_no_label():
    p, out = base()
    row = judge(p, out, status=MAX_STEPS)
    assert row["invalid_reason"] == "failed" and row["regime"] == "failed" and not row["in_model_range"]
    assert row["rig_limit"] == "not_judged"


# --------------------------------------------------------------------------- the frequency range


def _just_beyond(p, out) -> float:
    return 1.01 * judge(p, out)["model_max_hz"]


def test_a_whirl_beyond_the_coupled_mode_is_out_of_range():
    p, out = base()
    out[M("whirl_freq_hz")] = -_just_beyond(p, out)
    row = judge(p, out)
    assert not row["in_model_range"] and row["valid"] and row["range_freq_hz"] == -out[M("whirl_freq_hz")]


def test_an_impact_rate_beyond_it_by_more_than_one_impact_is_out_of_range():
    p, out = base()
    limit = judge(p, out)["model_max_hz"]
    window = out[M("t_final_s")] - out[M("win_start_s")]
    out[M("win_impact_rate_hz")] = 1.001 * limit + 0.5 / window  # beyond, but within one impact of it
    assert judge(p, out)["in_model_range"]
    out[M("win_impact_rate_hz")] = 1.01 * limit + 1.0 / window
    assert not judge(p, out)["in_model_range"]


def test_the_rings_whirl_counts_where_it_moves_more_than_a_share_of_the_gap():
    p, out = base()
    gap = p[P_("gap_m")]
    out[M("win_ring_whirl_freq_hz")] = -_just_beyond(p, out)
    out[M("win_ring_amp_mean_m")] = 0.019 * gap  # it barely moves: its own damped ringing, not the contact's
    assert judge(p, out)["in_model_range"]
    out[M("win_ring_amp_mean_m")] = 0.021 * gap
    assert not judge(p, out)["in_model_range"]


def test_a_case_stopped_beyond_the_range_is_out_of_it():
    p, out = base()
    out[M("beyond_model_stop_s")] = 0.9
    row = judge(p, out)
    assert not row["in_model_range"] and row["valid"]


def test_a_limit_set_by_hand_replaces_the_coupled_mode():
    p, out = base()
    whirl = abs(out[M("whirl_freq_hz")])
    assert judge(p, out, model_max_hz=1.01 * whirl)["in_model_range"]
    assert not judge(p, out, model_max_hz=0.99 * whirl)["in_model_range"]


# --------------------------------------------------------------------------- the rig's strength


@pytest.mark.parametrize("metric, value, limit, ratio", [
    ("torsion_max_rad", 1.0, "shaft_torsion", "shaft_shear_ratio"),  # 16 k_t phi / (pi d^3): 515 MPa a radian
    ("shaft_amp_max_m", 0.1, "shaft_bending", "shaft_bending_ratio"),  # 32 k_b R L / (pi d^3): 624 MPa at 0.1 m
    ("fn_max_n", 1e7, "contact_pressure", "contact_pressure_ratio"),  # Hertz's line contact under 10 MN
])
def test_each_strength_limit_alone_puts_a_cell_beyond_the_rig(metric, value, limit, ratio):
    p, out = base()
    assert 0.0 <= judge(p, out)[ratio] < 1.0
    out[M(metric)] = value
    row = judge(p, out)
    assert row[ratio] > 1.0 and row["within_rig_limits"] == 0.0 and row["rig_limit"] == limit
    assert row["valid"] and row["in_model_range"]  # strength is its own verdict


def test_no_material_no_strength_verdict():
    p, out = base()
    p[P_("material")] = 1.0  # none
    row = judge(p, out)
    assert np.isnan(row["within_rig_limits"]) and row["rig_limit"] == "not_judged"

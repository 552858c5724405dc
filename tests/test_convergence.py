"""The convergence study: its verdicts follow from its numbers, both ways, and the study runs."""
import math

from engine.convergence import Change, report, study, verdicts


def change(default, finest, column="win_amp_mean_m", regimes=("backward_rolling", "backward_rolling"), setting="rtol"):
    return Change("case A", setting, column, default, finest, *regimes)


def test_a_verdict_says_converged_only_when_every_column_is():
    good = [change(1.000e-3, 1.005e-3), change(0.0, 5e-8)]  # 0.5 %, and both at the noise floor
    assert all(c.converged for c in good)
    assert verdicts(good) == ["- `rtol`: every column of every case is converged to 1% at the default."]
    bad = good + [change(100.0, 105.0, column="win_fn_max_n")]
    (line,) = verdicts(bad)
    assert "not converged" in line and "`win_fn_max_n` (4.8%)" in line and "win_amp_mean_m" not in line


def test_a_changed_label_is_never_converged_and_is_named():
    flipped = change(1e-3, 1e-3, regimes=("impacting", "backward_rolling"))
    assert flipped.relative == 0.0 and not flipped.converged
    assert "The regime label itself changes in: case A." in verdicts([flipped])[0]
    assert change(math.nan, 1.0).relative == math.inf and change(math.nan, math.nan).converged


def test_the_study_runs_and_finds_what_the_physics_says():
    changes = study(cases={"rolling": {"mu": 0.3, "speed_hz": 2.29}, "free": {"mu": 0.1, "speed_hz": 1.0}},
                    studies={"v_eps_m_s": (1e-2, 1e-3)}, columns=("slip_ratio", "win_amp_mean_m"), t_end_s=4.0)
    by = {(c.case, c.column): c for c in changes}
    # In rolling the regularised law's slip follows v_eps: ten times smaller, not converged.
    assert not by[("rolling", "slip_ratio")].converged and by[("rolling", "slip_ratio")].relative > 1.0
    # The rolling radius is set by the contact's normal stiffness, not by v_eps.
    assert by[("rolling", "win_amp_mean_m")].converged
    assert all(by[("free", col)].converged for col in ("slip_ratio", "win_amp_mean_m"))
    text = report(changes)
    assert "| rolling | v_eps_m_s | backward_rolling |" in text and "not converged" in text


def test_each_study_starts_at_the_engines_default():
    from engine.cases import resolve_params, resolve_settings
    from engine.convergence import STUDIES

    defaults = {**resolve_params({}), **resolve_settings({})}
    assert all(values[0] == defaults[name] for name, values in STUDIES.items())

"""The paper's whirl directions, which the consistent model must reproduce (reduced runs)."""
import pytest

from engine.paper import paper_cases, run_cases, write_report


@pytest.fixture(scope="module")
def cases():
    picked = [c for c in paper_cases(reduced=True) if c.key.startswith(("fig6", "fig7", "exp_12hz"))]
    return run_cases(picked, models=("consistent",))


def test_consistent_model_reproduces_the_papers_whirl_directions(cases):
    for case in cases:
        row, _ = case.results["consistent"]
        assert row["status"] == "ok", case.key
        assert row["whirl_direction"] == case.paper_direction, (case.key, row["whirl_ratio"])


def test_backward_whirl_at_high_friction_is_a_full_rub(cases):
    for case in cases:
        row, _ = case.results["consistent"]
        if case.paper_direction == "backward":
            assert row["contact_regime"] == "full_rub", case.key
            assert row["regime"] in ("backward_rolling", "backward_slipping")


def test_report_is_written_with_every_case(tmp_path):
    path = write_report(tmp_path, reduced=True)
    text = path.read_text()
    assert "| case | paper says | consistent gives | paper-model gives | agrees? |" in text
    for key in ("Fig. 5, 1% torque", "Fig. 6", "Fig. 7", "12 Hz, dry"):
        assert key in text
    assert "the printed law ends `diverged`" in text and "give the same orbit (within 1 um) until" in text
    assert "| torque | paper (Hz) | best J_m (kg m^2) |" in text and "coefficient (Hz) | ratio (Hz)" in text
    assert "forward whirl over 4 starts" in text
    assert "**A flexible ring at 12 Hz (dry whip).**" in text
    assert "| start | cases | dry whip | backward rolling | no backward whirl | outside the model | failed |" in text
    assert "| case | paper says | coefficient | reproduced? | ratio | reproduced? |" in text
    for claim in ("No J_m brings", "higher still", "for any J_m"):
        assert claim not in text  # claims the numbers contradicted
    # The reduced dry-whip study (c_s 10 and 150 N s/m at mu 0.3, k_s 1e5 N/m): from rest, the damped
    # support whips at the rig's frequency, and the weak one does not (its whip is unstable).
    assert "**From rest**, 1 valid cell whips backward at 23 +- 2 Hz (23.4 Hz): support damping c_s 150 N s/m" in text
    assert "is therefore supported: the model whips at the rig's frequency, valid, from rest" in text
    for name in ("fig5_runup.png", "fig6_orbits.png", "fig7_orbits.png", "experiment_spectra.png", "dry_whip_map.png"):
        assert (tmp_path / name).stat().st_size > 10_000


def test_verdicts_say_reproduced_only_when_the_numbers_do():
    from engine.paper import agreement_cell, direction_verdict, number_verdict

    assert number_verdict(2.66, 2.656) == "reproduced" and number_verdict(3.71, 3.50) == "not reproduced"
    assert number_verdict(float("nan"), 1.0) == "not reproduced"
    ok = {"status": "ok", "valid": True, "invalid_reason": "none", "in_model_range": True}
    assert direction_verdict({**ok, "whirl_direction": "backward"}, "backward") == "reproduced"
    assert direction_verdict({**ok, "whirl_direction": "forward"}, "backward") == "not reproduced"
    assert direction_verdict({**ok, "status": "diverged", "whirl_direction": "diverged"}, "backward") == "not reproduced"
    # Whirling the paper's way in a cell the model cannot vouch for is said so, never "reproduced".
    sunk = {**ok, "whirl_direction": "backward", "valid": False, "invalid_reason": "penetration", "pen_ratio": 1.35}
    assert direction_verdict(sunk, "backward") == "reproduced outside the model's validity (penetration 1.35 gap)"
    assert direction_verdict({**sunk, "whirl_direction": "forward"}, "backward") == "not reproduced"
    # ... and so is a valid cell whirling faster than the planar model represents.
    fast = {**ok, "whirl_direction": "backward", "in_model_range": False, "whirl_freq_hz": -662.8,
            "range_freq_hz": 662.8, "model_max_hz": 41.1}
    assert direction_verdict(fast, "backward") == ("reproduced beyond the planar model's frequency range "
                                                   "(663 Hz against model_max_hz 41.1 Hz)")
    assert agreement_cell(direction_verdict(fast, "backward")).startswith("**yes, but beyond")
    assert agreement_cell(direction_verdict({**ok, "whirl_direction": "backward"}, "backward")) == "yes"


def test_two_orbits_part_where_they_first_differ():
    import numpy as np
    import pandas as pd

    from engine.paper import friction_work, parting

    t = np.linspace(0.0, 2.0, 201)
    a = pd.DataFrame({"t_s": t, "x_m": np.cos(t) * 1e-3, "y_m": np.sin(t) * 1e-3, "friction_power_w": np.ones_like(t)})
    b = a.copy()
    assert np.isnan(parting(a, b))
    b.loc[b["t_s"] >= 1.5, "x_m"] += 2e-6
    assert parting(a, b) == t[t >= 1.5][0]
    b.loc[b["t_s"] >= 1.8, "x_m"] = np.nan  # a diverged run's tail counts as apart, not as equal
    assert parting(a, b) == t[t >= 1.5][0]
    assert abs(friction_work(a) - 2.0) < 1e-12 and abs(friction_work(a, 1.0) - 1.0) < 1e-12


def _whip_study(whirl_hz, valid=True, runup_outcome="held"):
    """A two-start study: one machine from rest whirling at ``whirl_hz``, the same from a run-up."""
    import pandas as pd

    machine = {"c_s": 150.0, "mu": 0.3, "k_s": 1e5, "m_s": 0.38, "friction": "coulomb", "K_c": 1e9,
               "pred_whip_hz": -23.43, "pred_whip_growth_per_s": -17.0, "_status": "ok", "in_model_range": True}
    rest = {**machine, "grid": "from_rest", "drive": "constant_speed", "valid": valid,
            "regime": "backward_slipping" if whirl_hz < 0 else "impacting", "whirl_freq_hz": whirl_hz,
            "slip_ratio": 0.965, "pen_ratio": 0.0011, "win_ring_amp_mean_m": 1.1e-3, "dev_whip_hz": 1e-4,
            "dev_whip_ring_orbit": 1e-3, "runup_outcome": "none", "speed_final_hz": 12.0}
    runup = {**machine, "grid": "from_runup", "drive": "motor", "valid": True, "regime": "forward_rub",
             "whirl_freq_hz": 3.9, "slip_ratio": 1.02, "pen_ratio": 0.001, "win_ring_amp_mean_m": 1e-5,
             "pred_whip_hz": float("nan"), "pred_whip_growth_per_s": float("nan"), "dev_whip_hz": float("nan"),
             "dev_whip_ring_orbit": float("nan"), "runup_outcome": runup_outcome,
             "speed_final_hz": 3.9 if runup_outcome == "held" else 12.0}
    return pd.DataFrame([rest, runup])


def test_the_dry_whip_verdict_follows_the_study():
    from engine.paper import explain_dry_whip, whip_class

    found = "\n".join(explain_dry_whip(_whip_study(-23.4)))
    assert "is therefore supported: the model whips at the rig's frequency, valid, from rest." in found
    assert "**From rest**, 1 valid cell whips backward at 23 +- 2 Hz (23.4 Hz): support damping c_s 150 N s/m" in found
    assert "slip ratio 0.965, penetration 0.11 % of the gap, ring orbit 1.10 mm" in found
    # The run-up's machine is the from-rest cell's: its closed form says the whip exists, unreached.
    assert "no valid cell whips at 23 +- 2 Hz: its 1 cases end 1 no backward whirl. Rub held 1 of the run-ups " \
           "below 12 Hz for the whole cap (at 3.9 Hz); 0 reached 12 Hz" in found
    assert "for 1 of these 1 machines (support and friction): it exists there, and this start does not reach it; " \
           "from rest does." in found
    climbing = "\n".join(explain_dry_whip(_whip_study(-23.4, runup_outcome="short")))
    assert "Rub held 0 of the run-ups below 12 Hz for the whole cap, 1 were still climbing at the cap" in climbing
    assert "still climbing" not in found
    # Outside the band, or outside the model's validity, it is not found, from any start.
    for study in (_whip_study(-30.0), _whip_study(-23.4, valid=False)):
        text = "\n".join(explain_dry_whip(study))
        assert "not reproduced by this study: no start reaches a valid whip near 23 Hz" in text
        assert "is therefore supported" not in text
    invalid = _whip_study(-23.4, valid=False)
    assert list(whip_class(invalid)) == ["outside the model", "no backward whirl"]
    # One class per case: a slipping backward whirl is dry whip, a rolling one is not.
    rolling = _whip_study(-23.4).assign(regime=["backward_rolling", "forward_rub"])
    assert list(whip_class(rolling)) == ["backward rolling", "no backward whirl"]
    table = [line for line in found.splitlines() if line.startswith("| from rest | 1 |")]
    assert table == ["| from rest | 1 | 1 | 0 | 0 | 0 | 0 |"]


def test_the_reduced_dry_whip_config_is_the_studys_own_cut_down():
    from engine.paper import REDUCED_AXES, dry_whip_config

    full, reduced = dry_whip_config(), dry_whip_config(reduced=True)
    assert [g.name for g in reduced.grids] == [g.name for g in full.grids]
    for grid, cut in zip(full.grids, reduced.grids):
        for axis, kept in zip(grid.axes, cut.axes):
            assert kept.values == tuple(REDUCED_AXES[axis.key]) and set(kept.values) <= set(axis.values)
        assert grid.fixed == cut.fixed and grid.solver == cut.solver
    assert reduced.name == "dry_whip_reduced" and reduced.n_cases == 6

def test_the_experiments_spectrum_marks_the_rigs_measured_whirl_beside_1x(cases, tmp_path, monkeypatch):
    """The report compares the 12 Hz dry case with the rig's 23 Hz backward whirl: its spectrum
    marks that line at -23 Hz, where the comparison is read, beside the spin's +-1X."""
    from engine import paper, plots

    (dry,) = [c for c in cases if c.key == "exp_12hz"]
    drawn = []
    full = plots.full_spectrum

    def spy(*args, **kwargs):
        fig = full(*args, **kwargs)
        drawn.append({t.get_text(): t.xy[0] for t in kwargs["ax"].texts})
        return fig

    monkeypatch.setattr(plots, "full_spectrum", spy)
    paper._figure_spectra([dry], tmp_path / "spectra.png")
    (marks,) = drawn
    assert marks["rig 23 Hz"] == -paper.MEASURED_WHIP_HZ
    assert abs(marks["+1X"] - 12.0) < 0.05 and abs(marks["-1X"] + 12.0) < 0.05
    assert paper._measured_marks(next(c for c in cases if c.key.startswith("fig7"))) == {}  # no rig figure

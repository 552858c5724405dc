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
    assert "**A flexible ring at 12 Hz (dry whip).**" in text and "| K_c (N/m) | m_s (kg) | k_s (N/m) |" in text
    assert "| case | paper says | coefficient | reproduced? | ratio | reproduced? |" in text
    for claim in ("No J_m brings", "higher still", "for any J_m"):
        assert claim not in text  # claims the numbers contradicted
    for name in ("fig5_runup.png", "fig6_orbits.png", "fig7_orbits.png", "experiment_spectra.png"):
        assert (tmp_path / name).stat().st_size > 10_000


def test_verdicts_say_reproduced_only_when_the_numbers_do():
    from engine.paper import direction_verdict, number_verdict

    assert number_verdict(2.66, 2.656) == "reproduced" and number_verdict(3.71, 3.50) == "not reproduced"
    assert number_verdict(float("nan"), 1.0) == "not reproduced"
    ok = {"status": "ok", "valid": True, "invalid_reason": "none"}
    assert direction_verdict({**ok, "whirl_direction": "backward"}, "backward") == "reproduced"
    assert direction_verdict({**ok, "whirl_direction": "forward"}, "backward") == "not reproduced"
    assert direction_verdict({**ok, "status": "diverged", "whirl_direction": "diverged"}, "backward") == "not reproduced"
    # Whirling the paper's way in a cell the model cannot vouch for is said so, never "reproduced".
    sunk = {**ok, "whirl_direction": "backward", "valid": False, "invalid_reason": "penetration", "pen_ratio": 1.35}
    assert direction_verdict(sunk, "backward") == "reproduced outside the model's validity (penetration 1.35 gap)"
    assert direction_verdict({**sunk, "whirl_direction": "forward"}, "backward") == "not reproduced"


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


def test_the_dry_whip_verdict_follows_the_study():
    import pandas as pd

    from engine.paper import black_frequency_hz, explain_dry_whip

    def study(whirl_hz, valid):
        return pd.DataFrame([
            {"K_c": 1e6, "m_s": 0.38, "k_s": 6e4, "for_23_hz": True, "c_s": 10.0, "mu": 0.3, "status": "ok",
             "regime": "backward_slipping",
             "whirl_hz": whirl_hz, "slip": 0.5, "black_hz": black_frequency_hz(6e4, 0.38), "kinematic_hz": 150.0,
             "ring_mm": 1.0,
             "pen_ratio": 0.2, "valid": valid},
            {"K_c": 1e6, "m_s": 0.38, "k_s": 1e7, "for_23_hz": False, "c_s": 10.0, "mu": 0.3, "status": "ok",
             "regime": "backward_rolling",
             "whirl_hz": -90.0, "slip": 0.0, "black_hz": black_frequency_hz(1e7, 0.38), "kinematic_hz": 90.5,
             "ring_mm": 1.0,
             "pen_ratio": 3.0, "valid": False}])

    supported = "\n".join(explain_dry_whip(study(-23.5, True)))
    assert "is therefore supported" in supported
    assert "2 of the 2 end in backward whirl: 1 at the rolling kinematics" in supported
    assert "and 1 locked onto Black's frequency" in supported and "1 of these slip" in supported
    invalid = "\n".join(explain_dry_whip(study(-23.5, False)))
    assert "outside the contact's validity" in invalid
    absent = "\n".join(explain_dry_whip(study(-150.0, True)))
    assert "no cell reproduces it" in absent and "and 0 locked onto Black's frequency" in absent
    # A study that held the support damping and the friction fixed says so, and rules nothing out.
    assert "That rules nothing out: every run held c_s = 10, mu = 0.3" in absent
    assert "do not give dry whip here" not in absent
    assert black_frequency_hz(59834.28, 0.38) == pytest.approx(23.0, rel=1e-6)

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
    assert "runs away" in text  # the printed friction law's divergence is explained
    for name in ("fig5_runup.png", "fig6_orbits.png", "fig7_orbits.png", "experiment_spectra.png"):
        assert (tmp_path / name).stat().st_size > 10_000

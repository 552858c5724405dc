"""Survival of the wait for backward whirl: Kaplan-Meier against lifelines and a textbook case,
Wilson's interval, and the bias of the share that the maps used before."""
import warnings

import numpy as np
import pandas as pd
import pytest

from engine.analysis import kaplan_meier, naive_share, onset_probability, survival_at, wilson_interval

#: Freireich et al. (1963), the 6-MP arm of the leukaemia remission trial (weeks; False: censored),
#: the worked example of Kaplan-Meier in most survival texts (Klein & Moeschberger, ch. 4).
SIX_MP = ([6, 6, 6, 6, 7, 9, 10, 10, 11, 13, 16, 17, 19, 20, 22, 23, 25, 32, 32, 34, 35],
          [1, 1, 1, 0, 1, 0, 1, 0, 0, 1, 1, 0, 0, 0, 1, 1, 0, 0, 0, 0, 0])


def test_kaplan_meier_reproduces_the_textbook_6mp_estimates():
    curve = kaplan_meier(*SIX_MP)
    at = {t: survival_at(curve, t)["survival"] for t in (6, 7, 10, 13, 16, 22, 23)}
    expected = {6: 0.857, 7: 0.807, 10: 0.753, 13: 0.690, 16: 0.627, 22: 0.538, 23: 0.448}
    assert at == pytest.approx(expected, abs=1e-3)
    assert survival_at(curve, 6)["at_risk"] == 21 and survival_at(curve, 7)["at_risk"] == 17


def test_kaplan_meier_and_its_band_are_lifelines():
    import lifelines  # a test-only dependency (pyproject's test extra)

    rng = np.random.default_rng(3)
    # Unequal follow-up: onsets exponential, each replica stopping at its own time.
    onset = rng.exponential(3.0, 60)
    stop = rng.uniform(1.0, 8.0, 60)
    times, events = np.minimum(onset, stop), onset <= stop
    ours = kaplan_meier(times, events)
    fitter = lifelines.KaplanMeierFitter().fit(times, events)
    theirs = fitter.survival_function_.iloc[:, 0]
    band = fitter.confidence_interval_
    np.testing.assert_allclose(ours["survival"].to_numpy(), theirs.to_numpy(), rtol=1e-12)
    np.testing.assert_allclose(ours["t_s"].to_numpy(), theirs.index.to_numpy(), rtol=1e-12)
    finite = (ours["survival"] > 0) & (ours["survival"] < 1)
    np.testing.assert_allclose(ours.loc[finite, "lower"], band.iloc[:, 0].to_numpy()[finite], rtol=1e-9)
    np.testing.assert_allclose(ours.loc[finite, "upper"], band.iloc[:, 1].to_numpy()[finite], rtol=1e-9)
    np.testing.assert_array_equal(ours["at_risk"].to_numpy()[1:], fitter.event_table["at_risk"].to_numpy()[1:])


def test_the_share_switched_by_the_end_is_biased_where_follow_up_is_unequal():
    """Half the replicas stop early (a run-up on its speed target): counted as 'not switched', they
    pull the naive share down; the product limit counts them only while they were watched."""
    rng = np.random.default_rng(5)
    onset = rng.exponential(4.0, 4000)
    stop = np.where(rng.uniform(size=4000) < 0.5, 2.0, 10.0)
    times, events = np.minimum(onset, stop), onset <= stop
    truth = 1 - np.exp(-8.0 / 4.0)  # P(onset by 8 s)
    km = 1 - survival_at(kaplan_meier(times, events), 8.0)["survival"]
    assert km == pytest.approx(truth, abs=0.02)
    assert naive_share(times, events, 8.0) < truth - 0.2  # the old estimator: far too low


def test_wilson_interval():
    lo, hi = wilson_interval(np.array([0, 8, 16]), np.array([16, 16, 16]))
    # Wilson's formula by hand: 0 of n gives [0, z^2 / (n + z^2)] = [0, 0.194]; 8 of 16, 0.5 -/+ 0.220.
    assert lo[0] == pytest.approx(0.0, abs=1e-12) and hi[0] == pytest.approx(0.1936, abs=1e-3)
    assert lo[1] == pytest.approx(0.2800, abs=1e-3) and hi[1] == pytest.approx(0.7200, abs=1e-3)
    assert hi[2] == pytest.approx(1.0, abs=1e-12) and lo[2] == pytest.approx(0.8064, abs=1e-3)


def test_an_ensemble_whose_replicas_all_switch_at_once_is_one_draw():
    same = pd.DataFrame({"mu": 0.1, "_status": "ok", "t_final_s": 4.0, "backward_onset_s": 2.7, "replica": range(16),
                         "valid": True})
    spread = same.assign(mu=0.2, backward_onset_s=np.linspace(1.0, 3.0, 16))
    cells = onset_probability(pd.concat([same, spread]), ["mu"]).set_index("mu")
    assert cells.loc[0.1, "one_draw"] and cells.loc[0.1, "distinct_onsets"] == 1
    assert not cells.loc[0.2, "one_draw"] and cells.loc[0.2, "distinct_onsets"] == 16
    assert cells.loc[0.1, "p_backward"] == 1.0 and cells.loc[0.1, "wilson_lower"] == pytest.approx(0.8064, abs=1e-3)
    # Onsets a few milliseconds apart (the rule works at the steps) are one draw too; a tenth of a
    # second apart they are not.
    jitter = same.assign(mu=0.3, backward_onset_s=2.7 + np.linspace(0.0, 0.016, 16))
    wide = same.assign(mu=0.4, backward_onset_s=2.7 + np.linspace(0.0, 0.1, 16))
    cells = onset_probability(pd.concat([jitter, wide]), ["mu"]).set_index("mu")
    assert cells.loc[0.3, "one_draw"] and cells.loc[0.3, "distinct_onsets"] == 16
    assert cells.loc[0.3, "onset_spread_s"] == pytest.approx(0.016)
    assert not cells.loc[0.4, "one_draw"]


def _map(n_valid, n_invalid, rolling_out=0, rolling_in=0):
    """A synthetic map: cells at constant speed, some invalid by penetration, some rolling."""
    n = n_valid + n_invalid
    regime = ["no_contact"] * (n - rolling_out - rolling_in) + ["backward_rolling"] * (rolling_out + rolling_in)
    in_range = [True] * (n - rolling_out - rolling_in) + [False] * rolling_out + [True] * rolling_in
    return pd.DataFrame({
        "replica": 0, "regime": regime, "valid": [True] * n_valid + [False] * n_invalid,
        "invalid_reason": ["none"] * n_valid + ["penetration"] * n_invalid, "drive": "constant_speed",
        "in_model_range": in_range, "model_max_hz": 58.9, "whirl_ratio": -40.0, "speed_mean_hz": np.linspace(1, 12, n),
        "runup_outcome": "none", "pred_fwd_rub_radius_m": np.nan, "pred_fwd_rub_growth_per_s": np.nan,
        "pred_fwd_rub_mu_max": np.nan, "mu": 0.1,
        "whirl_direction": ["none"] * (n - rolling_out - rolling_in) + ["backward"] * (rolling_out + rolling_in),
        "whirl_freq_hz": -40.0})


def test_a_maps_sentences_follow_its_numbers_both_ways():
    from engine.analysis import map_summary, summary_lines

    good = summary_lines("a", map_summary(_map(97, 3, rolling_out=40)))
    assert "Valid physics: 97 of 100 (97.0%) (the target of 95%: met); invalid: 3 penetration." in good
    assert any(line.startswith("Most backward-rolling cells whirl beyond that range") for line in good)
    bad = summary_lines("b", map_summary(_map(90, 10, rolling_in=40)))
    assert "Valid physics: 90 of 100 (90.0%) (the target of 95%: not met); invalid: 10 penetration." in bad
    assert not any(line.startswith("Most backward-rolling") for line in bad)  # they lie inside the range
    assert any("Forward full rub: 0 cells" in line and "no cell settles onto it" in line for line in bad)


def test_onset_probability_can_count_valid_replicas_only():
    cell = pd.DataFrame({"mu": 0.1, "_status": "ok", "t_final_s": 4.0, "replica": range(4),
                         "backward_onset_s": [1.0, 2.0, np.nan, np.nan], "valid": [False, True, True, True]})
    every = onset_probability(cell, ["mu"]).iloc[0]
    valid = onset_probability(cell, ["mu"], valid_only=True).iloc[0]
    assert (every["n_replicas"], every["p_backward"], every["valid"]) == (4, 0.5, False)
    assert (valid["n_replicas"], valid["p_backward"], valid["valid"]) == (3, pytest.approx(1 / 3), True)


def _line(regimes, valid, **axes):
    """One line of cells along mu (0, 0.1, ...), with its regimes and validity."""
    mu = np.round(np.arange(len(regimes)) * 0.1, 10)
    return pd.DataFrame({"mu": mu, "whirl_direction": regimes, "valid": valid,
                         **{k: np.full(len(regimes), v) for k, v in axes.items()}})


def test_the_onset_is_the_first_cell_that_holds_and_says_whether_the_map_vouches_for_it():
    from engine.analysis import onset

    f, b = "forward", "backward"
    df = pd.concat([
        _line([f, f, b, b], [True] * 4, gap_m=0.5e-3, speed_hz=2.0),  # clean: onset 0.2, in (0.1, 0.2]
        _line([f, b, b, b], [True] * 4, gap_m=0.7e-3, speed_hz=2.0),  # in the grid's first step, (0, 0.1]
        _line([f, f, b, b], [True, True, False, True], gap_m=0.9e-3, speed_hz=2.0),  # the onset cell invalid
        _line([f, f, b, b], [True, False, True, True], gap_m=1.2e-3, speed_hz=2.0),  # the cell below invalid
        _line([b, b, b, b], [True] * 4, gap_m=1.6e-3, speed_hz=2.0),  # at the grid's first value
        _line([f, f, f, f], [True] * 4, gap_m=2.0e-3, speed_hz=2.0),  # none, all valid
        _line([f, f, f, f], [True, True, False, True], gap_m=0.5e-3, speed_hz=5.0),  # none, one invalid
        _line([f, b, f, b], [True] * 4, gap_m=0.9e-3, speed_hz=5.0),  # not monotonic
    ], ignore_index=True)
    first = onset(df).set_index(["gap_m", "speed_hz"])
    assert list(onset(df).columns[:2]) == ["gap_m", "speed_hz"]  # by: the axes that vary
    row = first.loc[(0.5e-3, 2.0)]
    assert (row.onset, row.below, row.trusted, row.monotonic) == (0.2, 0.1, True, True)
    # An invalid onset cell keeps its place (df[df.valid] would move the onset to 0.3) and is not trusted.
    row = first.loc[(0.9e-3, 2.0)]
    assert (row.onset, row.onset_valid, row.trusted, row.n_invalid) == (0.2, False, False, 1)
    naive = df[df.valid & (df.whirl_direction == b)].groupby(["gap_m", "speed_hz"])["mu"].min()
    assert naive[(0.9e-3, 2.0)] == 0.3
    assert first.loc[(1.2e-3, 2.0)].below_valid == False and not first.loc[(1.2e-3, 2.0)].trusted  # noqa: E712
    row = first.loc[(1.6e-3, 2.0)]
    assert row.onset == 0.0 and np.isnan(row.below) and not row.trusted  # it may lie below the grid
    assert row.at_grid_edge and first.loc[(1.2e-3, 2.0)].at_grid_edge == False  # noqa: E712  (0.2: the third)
    # No onset: trusted and at_grid_edge are NA; all_trusted says what the absence rests on.
    none = first.loc[(2.0e-3, 2.0)]
    assert np.isnan(none.onset) and pd.isna(none.trusted) and pd.isna(none.at_grid_edge) and none.all_trusted
    assert np.isnan(first.loc[(0.5e-3, 5.0)].onset) and not first.loc[(0.5e-3, 5.0)].all_trusted
    # The share of trusted onsets counts onsets only (NA left out), as the README's line says.
    with_onset = first[first.onset.notna()]
    assert first["trusted"].mean() == with_onset["trusted"].astype(bool).mean()
    row = first.loc[(0.9e-3, 5.0)]
    assert (row.onset, row.monotonic) == (0.1, False)
    edge = first.loc[(0.7e-3, 2.0)]
    assert (edge.onset, edge.below, edge.trusted, edge.at_grid_edge) == (0.1, 0.0, True, True)
    # The predicate as a callable and as a mask give the same; another axis and predicate too.
    same = onset(df, where=lambda d: d.whirl_direction == b, by=["gap_m", "speed_hz"])
    assert same.equals(onset(df, where=df.whirl_direction == b, by=["gap_m", "speed_hz"]))
    assert same.set_index(["gap_m", "speed_hz"])["onset"].equals(first["onset"])
    along_gap = onset(df[df.speed_hz == 2.0], axis="gap_m", where="mu >= 0.2", by=["mu"])
    assert along_gap.set_index("mu").loc[0.2, "onset"] == 0.5e-3


def test_the_map_axes_are_the_parameters_that_vary_not_the_starts():
    from engine.analysis import map_axes

    df = pd.DataFrame({"mu": [0.1, 0.2, 0.1, 0.2], "gap_m": [1e-3] * 4, "x0_m": [0.0, 1e-9, 2e-9, 3e-9],
                       "replica": [0, 0, 1, 1], "grid": ["cs"] * 4})
    assert map_axes(df) == ["mu", "replica"] and map_axes(df, "mu") == ["replica"]


def test_a_grid_of_a_map_as_an_xarray_dataset(tmp_path):
    from engine.analysis import to_xarray
    from engine.io.config import load_config
    from engine.sweep.run import run_sweep

    run_sweep(load_config("sweeps/smoke.toml"), out=tmp_path / "smoke", workers=2, progress=False)
    df = pd.read_parquet(tmp_path / "smoke")
    with pytest.raises(ValueError, match="give grid="):
        to_xarray(df)
    ds = to_xarray(df, grid="constant_speed")
    assert dict(ds.sizes) == {"gap_m": 2, "mu": 2, "speed_hz": 2}
    cs = df[df.grid == "constant_speed"]
    assert not [name for name in ds.variables if str(name).startswith("_")]  # the engine's bookkeeping left out
    assert "_case_id" in to_xarray(df, grid="constant_speed", bookkeeping=True)
    for _, row in cs.iterrows():  # every cell is its row (its own values, at most rounding off the coordinates)
        cell = ds.sel(mu=row.mu, gap_m=row.gap_m, speed_hz=row.speed_hz, method="nearest")
        assert cell["whirl_ratio"].item() == row.whirl_ratio or np.isnan(row.whirl_ratio)
        assert cell["regime"].item() == row.regime and bool(cell["valid"].item()) == row.valid
    assert ds["win_amp_max_m"].attrs["units"] == "m" and ds["gap_m"].attrs["units"] == "m"
    assert "critical speed" in ds["omega_c_hz"].attrs["description"]
    assert ds.attrs["drive"] == "constant_speed" and ds.attrs["K_c"] == cs.K_c.iloc[0]
    assert "torque_scale" not in ds and "torque_scale" not in ds.attrs  # a constant-speed grid never reads it
    runups = to_xarray(df, grid="runup")
    assert "torque_scale" in runups.dims and np.isnan(runups["target_reached"]).sum() == 0
    with pytest.raises(ValueError, match="share their values"):
        to_xarray(df, grid="constant_speed", dims=["mu", "gap_m"])


def _rig_map(dry_regime="backward_slipping", dry_whirl=-22.9, within=True, torque=4.5, in_range=True):
    """A synthetic map with the dry experiment's cell: constant-speed rows along mu at one gap and speed."""
    mu = [0.0, 0.1, 0.2, 0.3]
    return pd.DataFrame({
        "replica": 0, "grid": "constant_speed", "initial": "rest", "drive": "constant_speed", "ring": "flexible", "mu": mu,
        "gap_m": 0.9e-3, "speed_hz": 12.0, "regime": ["no_contact", "impacting", "impacting", dry_regime],
        "whirl_direction": ["none", "forward", "backward", "backward"], "whirl_freq_hz": [0.0, 3.0, -2.0, dry_whirl],
        "slip_ratio": [np.nan, 0.9, 0.95, 0.964], "valid": True, "invalid_reason": "none",
        "in_model_range": [True, True, in_range, True], "model_max_hz": [41.1, 52.2, 41.1, 41.1],
        "within_rig_limits": pd.array([True, True, True, within], dtype="boolean"),
        "rig_limit": ["none", "none", "none", "none" if within else "shaft_torsion"],
        "drive_torque_ratio": [1e-4, 0.1, 0.2, torque], "whirl_ratio": [0.0, 0.25, -0.17, -1.9],
        "speed_mean_hz": 12.0, "runup_outcome": "none", "pred_fwd_rub_radius_m": np.nan,
        "pred_fwd_rub_growth_per_s": np.nan, "pred_fwd_rub_mu_max": np.nan, "K_c": 1e9, "contact_width_m": 0.04,
        "fn_max_n": 100.0, "fn_mean_n": 90.0})


def test_the_rig_maps_sentences_follow_its_numbers_both_ways():
    from engine.analysis import map_summary, summary_lines

    good = "\n".join(summary_lines("a", map_summary(_rig_map())))
    assert "is backward slipping at -22.9 Hz (slip ratio 0.964), valid, in the model's range: as the rig" in good
    assert "Within the rig's strength" in good and "4 of 4 (100.0%) of the judged cells; none beyond it" in good
    assert "1 of 4 (25.0%) constant-speed cells took more than the paper's motor gives there, up to 4.5 times" in good
    assert "(the target of 90%: met)" in good and "Trusted (valid, in range and within the rig's strength): 4 of 4" in good
    assert "its closed form, pred_fwd_rub_*, is for a fixed ring" in good
    rolled = "\n".join(summary_lines("b", map_summary(_rig_map(dry_regime="backward_rolling", dry_whirl=-600.0,
                                                                 within=False, torque=30.0, in_range=False))))
    assert "is backward rolling at -600.0 Hz" in rolled and "not as the rig whirled" in rolled
    assert "3 of 4 (75.0%) of the judged cells (beyond it: 1 shaft torsion)" in rolled
    assert "(the target of 90%: not met)" in rolled and "Trusted (valid, in range and within the rig's strength): 2 of 4" \
        in rolled
    assert "up to 30 times" in rolled


def test_the_onset_table_marks_what_it_cannot_trust_and_two_maps_differ_per_grid():
    from engine.analysis import comparison, onset_lines

    first = _rig_map()
    second = pd.concat([first, first.assign(speed_hz=6.0, regime="no_contact", whirl_direction="none")])
    lines = onset_lines(second)
    assert lines[-2] == "|---|---|---|" and lines[-1] == "| 0.9 | - | 0.2 |"  # trusted: both cells
    beyond = second.copy()
    beyond.loc[(beyond.speed_hz == 12.0) & (beyond.mu == 0.2), "in_model_range"] = False
    assert onset_lines(beyond)[-1] == "| 0.9 | - | 0.2* |"  # the onset cell beyond the range: not trusted
    shaken = second.copy()
    shaken.loc[(shaken.speed_hz == 12.0) & (shaken.mu == 0.1), "within_rig_limits"] = False
    assert onset_lines(shaken)[-1] == "| 0.9 | - | 0.2* |"  # the cell below it beyond the rig's strength
    other = second.assign(regime="backward_rolling")
    compared = comparison(other, second)
    assert compared["per_grid"] == {"constant_speed": (8, 8)}
    assert compared["moves"][0] == ("backward_rolling", "no_contact", 5)


def test_a_datasets_coordinates_select_with_the_values_a_user_types():
    """A grid's arithmetic puts mu at 0.07500000000000001; ``.sel(mu=0.075)`` finds it."""
    from engine.analysis import to_xarray

    mu = np.arange(0.0, 0.2, 0.025)
    assert 0.075 not in set(mu)  # the grid's own sum, not the decimal
    df = pd.DataFrame({"mu": mu, "gap_m": 0.9e-3, "whirl_ratio": np.linspace(0, -1, len(mu)), "grid": "cs",
                       "_case_id": [f"{i:016x}" for i in range(len(mu))]})
    ds = to_xarray(df, grid="cs")
    assert ds["whirl_ratio"].sel(mu=0.075).item() == df["whirl_ratio"].iloc[3]
    assert ds["whirl_ratio"].sel(mu=0.074, method="nearest").item() == df["whirl_ratio"].iloc[3]


def test_onset_probability_says_a_map_of_single_starts_is_no_ensemble():
    one = pd.DataFrame({"mu": [0.1, 0.2], "_status": "ok", "t_final_s": 5.0, "backward_onset_s": [np.nan, 2.0],
                        "backward_censored": [True, False], "valid": True})
    with pytest.warns(UserWarning, match="every cell has one start, no ensemble"):
        onset_probability(one, ["mu"])
    two = pd.concat([one, one])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        onset_probability(two, ["mu"])


def test_the_flagship_report_counts_the_onsets_the_grid_places():
    """docs/flagship.md's onset sentence says how many onsets lie in the grid's first step of mu
    (``at_grid_edge``): counted from the map, so it moves with it."""
    from engine.analysis import onset_lines

    f, b = "forward", "backward"
    lines = [_line([f, b, b, b], [True] * 4, gap_m=0.5e-3, speed_hz=2.0),  # in (0, 0.1]: the grid's first step
             _line([f, f, b, b], [True] * 4, gap_m=0.9e-3, speed_hz=2.0),
             _line([f, f, f, f], [True] * 4, gap_m=1.2e-3, speed_hz=2.0)]
    df = pd.concat(lines, ignore_index=True).assign(drive="constant_speed", replica=0)
    said = onset_lines(df)[0]
    assert "(2 of the 3 gap and speed pairs, 2 of those onsets trusted" in said
    assert "; 1 of them in the grid's first step of mu (at_grid_edge)" in said
    df.loc[(df.gap_m == 0.9e-3) & (df.mu == 0.1), "whirl_direction"] = b  # now in the first step too
    assert "; 2 of them in the grid's first step of mu" in onset_lines(df)[0]

"""Onset of backward whirl as survival data: the onset time and its censoring, replicas of a cell
perturbed deterministically, and the probability and survival figures built from them."""
import math
import textwrap

import numpy as np
import pandas as pd
import pytest

import engine
from engine import plots
from engine.io.config import ConfigError, load_config
from engine.metrics.online import ONSET_FORWARD_TOLERANCE_RAD
from engine.sweep.run import run_sweep


def offline_onset(traj, revolutions, tolerance=ONSET_FORWARD_TOLERANCE_RAD):
    """The documented rule, applied to a recorded trajectory: the start of the last stretch in
    which the whirl angle never rose more than ``tolerance`` above its lowest value, if the
    whirl went back ``revolutions`` turns in it."""
    psi = np.unwrap(np.arctan2(traj["y_m"], traj["x_m"]))
    t = traj["t_s"].to_numpy()
    anchor_t, anchor_psi, low = 0.0, psi[0], psi[0]
    for ti, p in zip(t, psi):
        if p > low + tolerance:
            anchor_t, anchor_psi, low = ti, p, p
        low = min(low, p)
    revs = (anchor_psi - low) / (2 * math.pi)
    return (anchor_t if revs >= revolutions else math.nan), revs


@pytest.mark.parametrize("mu, speed_hz, backward", [(0.3, 2.29, True), (0.1, 4.0, True), (0.02, 2.29, False)])
def test_the_onset_time_follows_its_rule_on_the_trajectory(mu, speed_hz, backward):
    row, traj = engine.simulate(mu=mu, speed_hz=speed_hz, t_end_s=4.0, record=2e-4)
    onset, revs = offline_onset(traj, 3.0)
    assert row["backward_censored"] == (not backward) == math.isnan(row["backward_onset_s"])
    if backward:
        # The kernel applies the rule at its steps' end points, the reference at 0.2 ms samples.
        # In the last bounces before rolling, many forward excursions come close to the quarter
        # turn, so which one is the last to exceed it depends on the sampling: the onset is
        # defined to within those bounces.  The kernel's value must lie among the reference's
        # for thresholds 20 % either side (a few hundredths of a second apart), give or take one
        # step: it sees a crossing at the end of the step it happens in (h_max_s = 10 ms).
        near = [offline_onset(traj, 3.0, f * ONSET_FORWARD_TOLERANCE_RAD)[0] for f in (0.8, 0.9, 1.0, 1.1, 1.2)]
        assert min(near) - 0.01 <= row["backward_onset_s"] <= max(near) + 0.01, (row["backward_onset_s"], near)
        assert max(near) - min(near) < 0.05
        assert abs(row["backward_revs"] - revs) < 0.02 * revs
        assert row["whirl_direction"] == "backward" and 0.0 < row["backward_onset_s"] < 4.0
    else:
        assert math.isnan(onset) and row["backward_revs"] < 3.0


def test_a_start_already_rolling_backward_has_onset_zero_and_more_turns_need_more_time():
    r = engine.simulate(mu=0.3, t_end_s=1.0, x0_m=1.68e-3, vy0_m_s=-0.05 * 2 * math.pi * 2.29)
    assert r["backward_onset_s"] == 0.0
    strict = engine.simulate(mu=0.3, t_end_s=1.0, x0_m=1.68e-3, vy0_m_s=-0.05 * 2 * math.pi * 2.29,
                             onset_revolutions=1e6)
    assert strict["backward_censored"] and strict["backward_revs"] == r["backward_revs"]


ENSEMBLE = """
name = "ens"
block_size = 6
[solver]
t_end_s = 2.0
[ensemble]
replicas = 6
perturb_mm = 1e-3
[[grid]]
name = "cs"
[grid.axes]
mu = [0.02, 0.3]
"""


def write(tmp_path, text, name="ens.toml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return load_config(path)


def test_replicas_are_perturbed_deterministically_and_replica_0_is_the_case_itself(tmp_path):
    config = write(tmp_path, ENSEMBLE)
    assert config.n_cases == 12
    run_sweep(config, out=tmp_path / "a", workers=2, progress=False)
    run_sweep(write(tmp_path, ENSEMBLE, "again.toml"), out=tmp_path / "b", workers=1, progress=False)
    a, b = (pd.read_parquet(tmp_path / d).sort_values("_case_id").reset_index(drop=True) for d in "ab")
    pd.testing.assert_frame_equal(a.drop(columns="_runtime_s"), b.drop(columns="_runtime_s"))
    assert a["_case_id"].is_unique and sorted(a["replica"].unique()) == list(range(6))
    offset = np.hypot(a["x0_m"], a["y0_m"])
    assert (offset[a["replica"] == 0] == 0).all()
    assert (offset[a["replica"] > 0] > 0).all() and (offset <= 1e-6).all()
    single = write(tmp_path, ENSEMBLE.replace("replicas = 6", "replicas = 1"), "single.toml")
    run_sweep(single, out=tmp_path / "one", workers=1, progress=False)
    one = pd.read_parquet(tmp_path / "one")
    assert set(one["_case_id"]) == set(a.loc[a["replica"] == 0, "_case_id"])  # the same cases, the same ids


@pytest.mark.parametrize("old, new, key", [
    ("replicas = 6", "replicas = 0", "ensemble.replicas"),
    ("replicas = 6", 'replicas = "six"', "ensemble.replicas"),
    ("perturb_mm = 1e-3", "", "ensemble"),
    ("perturb_mm = 1e-3", "perturb_mm = -1.0", "ensemble.perturb_mm"),
    ("perturb_mm = 1e-3", "perturb_mm = 1e-3\nperturb_m = 1e-6", "ensemble"),
    ("perturb_mm = 1e-3", "perturb_mm = 1e-3\nseed = 3", "ensemble.seed"),
    ("mu = [0.02, 0.3]", "mu = [0.02, 0.3]\nreplica = [0, 1]", "grid[0].axes.replica"),
])
def test_bad_ensembles_are_refused(tmp_path, old, new, key):
    with pytest.raises(ConfigError, match=key.replace("[", r"\[").replace("]", r"\]")):
        write(tmp_path, ENSEMBLE.replace(old, new))


def test_an_ensemble_with_a_boundary_search_is_refused(tmp_path):
    text = ENSEMBLE.replace("mu = [0.02, 0.3]", "speed_hz = [2.29]") + \
        "[boundary]\naxis = \"mu\"\nstart = 0.0\nstop = 0.3\ntolerance = 0.02\n"
    with pytest.raises(ConfigError, match="ensemble: replicas are for sweeps"):
        write(tmp_path, text)


def test_survival_curves_step_down_at_each_onset_and_tick_the_censored():
    from engine.analysis import kaplan_meier

    # Two switch at 1 and 2.5 s; one stops (a run-up on its target) at 2 s; one runs to 5 s.
    curve = kaplan_meier([1.0, 2.5, 2.0, 5.0], [True, True, False, False]).assign(cell="a")
    fig = plots.survival_curves(curve, 5.0)
    step, ticks = fig.axes[0].get_lines()[:2]
    assert list(step.get_xdata()) == [0.0, 1.0, 2.0, 2.5, 5.0, 5.0]
    # After the censoring at 2 s only 2 are at risk: the drop at 2.5 s is to 0.75 x 1/2, not to 0.5.
    assert list(step.get_ydata()) == [1.0, 0.75, 0.75, 0.375, 0.375, 0.375]
    assert list(ticks.get_xdata()) == [2.0, 5.0]


def test_the_probability_map_draws_its_contours():
    cells = pd.DataFrame({"mu": np.repeat([0.0, 0.1, 0.2], 3), "speed_hz": np.tile([1.0, 2.0, 3.0], 3),
                          "p_backward": [0.0, 0.0, 0.2, 0.0, 0.4, 0.8, 0.3, 1.0, 1.0]})
    fig = plots.probability_map(cells, "mu", "speed_hz")
    ax, bar = fig.axes
    assert len(ax.collections) >= 2  # the mesh and the contour set
    # Only the median is labelled on the map (close levels' labels collided); every level is a line
    # on the colour bar, at its value.
    assert {t.get_text() for t in ax.texts} == {"50%"}
    from matplotlib.collections import LineCollection

    drawn = [seg for c in bar.collections if isinstance(c, LineCollection) for seg in c.get_segments()]
    assert sorted(round(seg[0][1], 6) for seg in drawn) == [0.1, 0.5, 0.9]


def test_an_ensemble_sweep_gets_probability_and_survival_figures(tmp_path):
    from engine import cli

    config = write(tmp_path, ENSEMBLE.replace("mu = [0.02, 0.3]", "mu = [0.02, 0.3]\nspeed_hz = [2.29, 3.0]"))
    run_sweep(config, out=tmp_path / "ens", workers=2, progress=False)
    assert cli.main(["plot", str(tmp_path / "ens")]) == 0
    names = {p.name for p in (tmp_path / "ens" / "_figures").iterdir()}
    assert {"cs_p_backward.png", "cs_survival.png", "cs_regimes.png"} <= names
    from engine.analysis import onset_probability

    cells = onset_probability(pd.read_parquet(tmp_path / "ens"), ["mu", "speed_hz"])
    assert (cells["n_replicas"] == 6).all()
    p = cells.set_index(["mu", "speed_hz"])["p_backward"]
    assert p[(0.3, 3.0)] == 1.0 and p[(0.02, 3.0)] == 0.0  # rolls within 2 s from every start / bounces forward


def test_what_spreads_a_run_ups_onset_is_a_start_off_centre_not_the_unbalance_angle():
    """The Fig. 6 run-up at mu 0.01 (100 % torque, gap 0.9 mm) turns backward as it passes its
    resonance, at a time the passage sets: starts within 1 nm of the centre, or with the unbalance
    turned (which only turns the whole motion, the ring being round and centred), switch within a
    few hundredths of a second of each other (the onset rule's own resolution at the steps).
    Starts up to 0.1 mm off centre spread it by tenths of a second.  docs/analysis.md, survival data.

    Over 24 draws of each (seeded by the parameter vector, so a new field order draws anew), any 8
    of the 1-nm starts spread by 0.05-0.07 s, in two clusters about 0.05 s apart (2.66 and 2.71 s),
    and any 8 of the 0.1-mm ones by 0.28-0.48 s: hence the bounds, with room for a draw beyond those
    seen.  The turned unbalance falls in the same two clusters (2.657, 2.718, 2.721 s once the gap
    was stored as 0.0009 exactly, one ulp from before, which had put all three in one)."""
    from engine.paper import onset_distribution

    params = dict(drive="motor", torque_scale=1.0, mu=0.01, gap_mm=0.9)
    near = onset_distribution(params, 8, 6.0, perturb_m=1e-9)
    far = onset_distribution(params, 8, 6.0, perturb_m=1e-4)
    assert np.isfinite(near).all() and np.isfinite(far).all()
    assert np.ptp(near) < 0.1 and np.ptp(far) > 0.2 and np.ptp(far) > 2.5 * np.ptp(near)
    turned = [engine.simulate(t_end_s=6.0, theta0_rad=a, **params) for a in (0.0, 0.3, 1.0)]
    assert np.ptp([r["backward_onset_s"] for r in turned]) < 0.1 < np.ptp(far)
    peaks = [r["peak_amp_m"] for r in turned]
    # The same motion, turned: its peak agrees to 1e-3 (3e-4 measured), what rtol 1e-6 keeps of a
    # motion through impacts that start at other points of the integrator's steps.
    assert np.ptp(peaks) < 1e-3 * peaks[0]


def test_the_onset_is_the_end_of_the_step_that_turned_forward_last():
    """The rule at the metrics' own level, on steps laid out by hand (0.1 s long, far longer than
    any tolerance): the disk whirls back, turns forward by more than a quarter turn inside one step,
    then whirls back four turns.  The onset is the end of that forward step, to the last bit, and
    the backward turns are counted from there."""
    from engine.cases import param_vector, resolve_params, resolve_settings, settings_vector
    from engine.metrics.online import METRIC_NAMES, N_ACC, N_METRICS, metrics_finalize, metrics_init, metrics_update
    from engine.model.state import I_OMEGA, I_THETA, I_VX, I_VY, I_X, I_Y, N_STATE

    p = param_vector(resolve_params({"ring": "none", "speed_hz": 2.0}))
    s = settings_vector(resolve_settings({"t_end_s": 10.0, "window_start_fraction": 0.0}))
    radius, dt, spin = 1e-4, 0.1, 2 * math.pi * 2.0

    def state(t, psi, psi_dot):
        y = np.zeros(N_STATE)
        y[I_X], y[I_Y] = radius * math.cos(psi), radius * math.sin(psi)
        y[I_VX], y[I_VY] = -radius * psi_dot * math.sin(psi), radius * psi_dot * math.cos(psi)
        y[I_THETA], y[I_OMEGA] = spin * t, spin
        return y

    turns = [-0.3] * 5 + [2.0] + [-0.4] * 64  # rad per step: back, one step forward, back 25.6 rad
    acc, out = np.zeros(N_ACC), np.zeros(N_METRICS)
    y0 = state(0.0, 0.0, turns[0] / dt)
    metrics_init(acc, out, y0, p, s)
    t0, psi, f, mid = 0.0, 0.0, np.zeros(N_STATE), np.zeros(N_STATE)
    for k, d_psi in enumerate(turns):
        t1, psi = t0 + dt, psi + d_psi
        y1 = state(t1, psi, d_psi / dt)
        metrics_update(acc, out, t0, y0, f, t1, y1, f, mid, p, s)
        if d_psi > 0:
            forward_step_end = t1
        t0, y0 = t1, y1
    metrics_finalize(acc, out, t0, y0, len(turns), 0, len(turns), p, s)
    assert out[METRIC_NAMES.index("backward_onset_s")] == forward_step_end
    assert out[METRIC_NAMES.index("backward_revs")] == pytest.approx(64 * 0.4 / (2 * math.pi), rel=1e-12)

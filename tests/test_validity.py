"""Validity on the data and on the figures: which cells can be trusted, judged on the analysis
window, marked on every map, and overlays whose colours show the boundary's own quantity."""
import numpy as np
import pandas as pd
import pytest

import engine
from engine import analysis, plots
from engine.integrator.status import DIVERGED, MAX_STEPS, OK
from engine.metrics.classify import classify
from engine.metrics.online import METRIC_NAMES, N_METRICS
from engine.model.params import N_PARAMS
from engine.model.rotor import P_GAP_M

GAP = 1e-3


def block(rows):
    """A parameter and metric block from (status, pen_max_m, win_pen_max_m) rows."""
    P = np.zeros((len(rows), N_PARAMS))
    P[:, P_GAP_M] = GAP
    OUT = np.zeros((len(rows), N_METRICS))
    status = np.array([r[0] for r in rows])
    OUT[:, METRIC_NAMES.index("pen_max_m")] = [r[1] for r in rows]
    OUT[:, METRIC_NAMES.index("win_pen_max_m")] = [r[2] for r in rows]
    OUT[:, METRIC_NAMES.index("target_reached")] = np.nan  # no run-up speed target
    OUT[:, METRIC_NAMES.index("settled")] = np.nan  # settling not judged
    return P, OUT, status


def test_validity_is_judged_on_the_window_and_says_why():
    P, OUT, status = block([
        (OK, 0.1 * GAP, 0.1 * GAP),        # shallow throughout: valid
        (OK, 3.0 * GAP, 0.1 * GAP),        # deep only in the start-up transient: the window is what the label describes
        (OK, 3.0 * GAP, 0.8 * GAP),        # deep in the window: the labels follow the contact stiffness
        (MAX_STEPS, 0.0, 0.0),             # the solver gave up: no label at all
        (DIVERGED, 0.1 * GAP, 0.0),        # broke loose without sinking in: a result
        (DIVERGED, 5.0 * GAP, 0.0),        # broke loose through the ring: judged over the run, as it has no window
    ])
    labels = classify(P, OUT, status)
    assert list(labels["invalid_reason"]) == ["none", "none", "penetration", "failed", "none", "penetration"]
    assert list(labels["valid"]) == [True, True, False, False, True, False]
    assert list(labels["pen_exceeded"]) == [False, False, True, False, False, True]
    # The threshold moves the verdict: with the limit at one gap, 0.8 gaps is trusted.
    assert classify(P, OUT, status, {"pen_flag_fraction": 1.0})["valid"][2]


def test_the_window_penetration_is_measured_in_the_window():
    """A rolling case sinks deep at 12 Hz; a slow case that never touches the ring does not."""
    deep = engine.simulate(mu=0.3, speed_hz=12.0, t_end_s=2.0)
    assert deep["regime"] == "backward_rolling"
    assert deep["win_pen_max_m"] > 0.5 * 0.9e-3 and not deep["valid"] and deep["invalid_reason"] == "penetration"
    assert deep["win_pen_max_m"] <= deep["pen_max_m"]
    free = engine.simulate(mu=0.3, speed_hz=1.0, t_end_s=2.0)
    assert free["win_pen_max_m"] == 0.0 and free["valid"] and free["invalid_reason"] == "none"


def _map_frame():
    mu = [0.0, 0.1, 0.2, 0.3]
    speed = [1.0, 2.0, 4.0]
    rows = []
    for j, s in enumerate(speed):
        for i, m in enumerate(mu):
            regime = ["no_contact", "impacting", "impacting", "backward_rolling"][i]
            direction = {0: "none", 1: "forward", 2: "backward", 3: "backward"}[i]
            valid = not (i == 3 and j == 2)  # one deep rolling cell
            rows.append({"mu": m, "speed_hz": s, "regime": regime, "whirl_direction": direction,
                         "contact_regime": "impacting" if regime == "impacting" else ("full_rub" if i == 3 else "no_contact"),
                         "valid": valid, "win_amp_max_m": 1e-3 * (1 + i + j)})
    return pd.DataFrame(rows)


def _hatched(ax):
    return [p for p in ax.patches if p.get_hatch()]


def test_the_regime_map_hatches_invalid_cells_and_shows_impact_directions():
    df = _map_frame()
    fig = plots.regime_map(df, "mu", "speed_hz")
    ax = fig.axes[0]
    assert len(_hatched(ax)) == (~df["valid"]).sum() == 1
    (cell,) = _hatched(ax)
    x0, y0 = cell.get_xy()
    assert x0 < 0.3 < x0 + cell.get_width() and y0 < 4.0 < y0 + cell.get_height()
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "invalid (see invalid_reason): 1 cell" in legend
    assert "impacting, forward whirl" in legend and "impacting, backward whirl" in legend
    markers = {c.get_paths()[0].vertices.tobytes(): len(c.get_offsets()) for c in ax.collections[1:]}
    assert sorted(markers.values()) == [3, 3]  # three impacting cells each way, one marker per cell
    all_valid = plots.regime_map(df.assign(valid=True), "mu", "speed_hz").axes[0]
    assert not _hatched(all_valid) and not any("invalid" in t.get_text() for t in all_valid.get_legend().get_texts())


def _cells_hatched(ax, hatch):
    """The (mu, speed) centres of the cells ``ax`` hatches with ``hatch``."""
    return sorted((round(p.get_x() + p.get_width() / 2, 3), round(p.get_y() + p.get_height() / 2, 3))
                  for p in _hatched(ax) if p.get_hatch() == hatch)


def test_a_cell_beyond_the_models_range_or_the_rigs_strength_is_drawn_apart_from_invalid_and_trusted_ones():
    """The one answer (analysis.untrusted_marks) on the map: each reason its own hatch and its own
    legend entry with its count, a trusted cell none; a cell beyond both carries both."""
    df = _map_frame()
    df["in_model_range"] = ~((df["mu"] == 0.3) & df["speed_hz"].isin([1.0, 2.0]))
    df["within_rig_limits"] = ~((df["mu"] == 0.3) & (df["speed_hz"] == 1.0))
    ax = plots.regime_map(df, "mu", "speed_hz").axes[0]
    hatches = {mark: hatch for mark, (hatch, _) in plots.UNTRUSTED_HATCHES.items()}
    assert len(set(hatches.values())) == 3
    assert len(_cells_hatched(ax, hatches["invalid"])) == 1
    # The edges are geometric on this log-spaced speed axis: the centres sit near, not at, the speeds.
    rolling_range = _cells_hatched(ax, hatches["beyond_model_range"])
    assert len(rolling_range) == 2 and all(abs(mu - 0.3) < 0.01 for mu, _ in rolling_range)
    (rig,) = _cells_hatched(ax, hatches["beyond_rig_strength"])
    assert rig == min(rolling_range, key=lambda cell: cell[1])  # the slowest: beyond both
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "valid, beyond the model's frequency range: 2 cells" in legend
    assert "valid, beyond the rig's strength (rig_limit): 1 cell" in legend
    trusted = df[analysis.trusted_cells(df)]
    assert len(trusted) == len(df) - 3
    # A metric map marks the same cells, with the same legend below the panel.
    metric = plots.metric_map(df, "mu", "speed_hz", "win_amp_max_m")
    assert _cells_hatched(metric.axes[0], hatches["beyond_model_range"]) == rolling_range
    assert "valid, beyond the model's frequency range: 2 cells" in [t.get_text() for t in metric.legends[0].get_texts()]


def test_metric_maps_hide_invalid_cells_on_request():
    df = _map_frame()
    shown = plots.metric_map(df, "mu", "speed_hz", "win_amp_max_m").axes[0].collections[0].get_array()
    hidden = plots.metric_map(df, "mu", "speed_hz", "win_amp_max_m", valid_only=True).axes[0].collections[0].get_array()
    assert np.ma.count_masked(shown) == 0 and np.ma.count_masked(hidden) == 1
    assert hidden.max() < shown.max()  # the deep cell had the largest amplitude


@pytest.mark.parametrize("predicate, column", [("backward", "whirl_direction"), ("contact", "contact_regime"),
                                               ("regime", "regime")])
def test_a_boundary_overlay_colours_its_own_quantity_and_names_it(predicate, column):
    df = _map_frame()
    crossings = pd.DataFrame({"speed_hz": [1.0, 2.0, 4.0], "crossing": [0, 0, 0], "estimate": [0.15, 0.15, 0.15],
                              "predicate": [predicate] * 3})
    fig = plots.boundary_over_map(df, crossings, "mu", "speed_hz", None)
    ax = fig.axes[0]
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert f"boundary of predicate '{predicate}'" in legend
    _, colours = plots.PREDICATE_MAPS[predicate]
    expected = {n.replace("_", " ") for n in df[column].astype(str)}
    assert expected <= set(legend) and len(set(colours)) >= len(expected)
    # The cells beneath carry the codes of the predicate's column, not the regimes'.
    codes = ax.collections[0].get_array().compressed()
    names = list(colours)
    drawn = {names[int(c)] for c in codes}
    assert drawn == set(df[column].astype(str))


def test_a_boundary_line_breaks_where_an_outer_point_has_no_crossing_and_an_empty_panel_says_why():
    """At 2 Hz (a no-contact band, say) the search found no crossing: the line joins 1 Hz to
    nothing and goes on from 4 Hz, instead of drawing a straight line across the band; the gap
    whose search found no crossing at all says so on its panel."""
    one = _map_frame()
    df = pd.concat([one.assign(gap_m=0.5e-3), one.assign(gap_m=0.9e-3)], ignore_index=True)
    df["speed_hz"] = df["speed_hz"].replace({2.0: 4.0, 4.0: 8.0})  # the map at 1, 4 and 8 Hz
    speeds = [1.0, 2.0, 4.0, 8.0]
    outer = pd.DataFrame([{"gap_mm": g, "speed_hz": v} for g in (0.5, 0.9) for v in speeds])
    crossings = pd.DataFrame({"gap_mm": [0.5, 0.5, 0.5], "speed_hz": [1.0, 4.0, 8.0], "crossing": [0, 0, 0],
                              "estimate": [0.15, 0.12, 0.1], "predicate": ["backward"] * 3})
    fig = plots.boundary_over_map(df, crossings, "mu", "speed_hz", "gap_m", facet_key="gap_mm", outer=outer,
                                  x_range=(0.0, 0.4))
    first, second = fig.axes[0], fig.axes[1]
    pieces = [list(line.get_ydata()) for line in first.get_lines() if line.get_color() == "k"]
    assert sorted(pieces) == [[1.0], [4.0, 8.0]]  # broken across 2 Hz, not one line 1-4-8
    assert not [line for line in second.get_lines() if line.get_color() == "k"]
    (note,) = [t.get_text() for t in second.texts]
    assert "no crossing" in note and "0.4" in note and "'backward' does not change" in note
    assert "breaks where an outer point has no crossing" in fig._suptitle.get_text()
    # A gap the search never looked at says that instead.
    searched = plots.boundary_over_map(df, crossings, "mu", "speed_hz", "gap_m", facet_key="gap_mm",
                                       outer=outer[outer.gap_mm == 0.5], x_range=(0.0, 0.4))
    (note,) = [t.get_text() for t in searched.axes[1].texts]
    assert note.startswith("not searched") and "0.5" in note
    # Without the outer grid (a caller that has none) the line joins every crossing, as before.
    plain = plots.boundary_over_map(df, crossings, "mu", "speed_hz", "gap_m", facet_key="gap_mm")
    assert [list(line.get_ydata()) for line in plain.axes[0].get_lines() if line.get_color() == "k"] == [
        [1.0, 4.0, 8.0]]


def test_a_run_up_ends_on_its_speed_target_and_its_window_opens_at_a_speed():
    row, traj = engine.simulate(drive="motor", ring=0, torque_scale=1.0, t_end_s=8.0, stop_speed_ratio=4.0,
                                window_start_fraction=0.5, record=1e-3)
    target = 4.0 * row["omega_c_hz"]
    assert row["target_reached"] is True and row["t_final_s"] < 1.0  # not the 8 s cap
    assert target <= row["speed_final_hz"] < 1.01 * target
    # The window is the part of the run above half the target speed.
    spin = traj["omega_rad_s"] / (2 * np.pi)
    opens = traj["t_s"][spin >= 0.5 * target].iloc[0]
    inside = spin[traj["t_s"] >= opens]
    assert 0.5 * target <= row["speed_mean_hz"] <= target
    assert abs(row["speed_mean_hz"] - inside.mean()) < 0.02 * row["speed_mean_hz"]
    assert row["valid"] and row["invalid_reason"] == "none"


def test_a_run_up_that_runs_out_of_time_before_its_target_is_short():
    row = engine.simulate(drive="motor", ring=0, torque_scale=0.01, t_end_s=5.0, stop_speed_ratio=2.0)
    assert row["target_reached"] is False and row["t_final_s"] == 5.0
    assert not row["valid"] and row["invalid_reason"] == "short"
    plain = engine.simulate(drive="motor", ring=0, torque_scale=0.01, t_end_s=5.0)
    assert plain["target_reached"] is None and plain["invalid_reason"] == "none"  # no target: not judged


def test_a_speed_target_is_refused_at_constant_speed(tmp_path):
    from engine.io.config import ConfigError, load_config

    with pytest.raises(ValueError, match="stop_speed_ratio"):
        engine.simulate(stop_speed_ratio=2.0)
    path = tmp_path / "c.toml"
    path.write_text('name = "c"\n[solver]\nstop_speed_ratio = 2.0\n[[grid]]\nname = "cs"\n[grid.axes]\nmu = [0.1]\n')
    with pytest.raises(ConfigError, match=r"solver\.stop_speed_ratio: the constant_speed drive holds its speed"):
        load_config(path)


@pytest.mark.parametrize("params, settles", [
    ({"mu": 0.3}, True),                               # rolling settles within a second or two
    ({"mu": 0.1, "speed_hz": 1.0, "zeta_b": 0.05}, True),  # a damped free orbit settles once the start-up decays
    ({"mu": 0.1, "speed_hz": 1.0}, False),             # the paper's damping (zeta 2e-4): the start-up beats on
    ({"mu": 0.01}, False),                             # chaotic impacting never repeats itself
])
def test_settling_is_judged_on_consecutive_windows_and_a_settled_case_may_stop_early(params, settles):
    full = engine.simulate(t_end_s=20.0, settle_window_s=0.5, **params)
    assert bool(full["settled"]) == settles and full["t_final_s"] == 20.0 and full["settle_saved_s"] == 0.0
    early = engine.simulate(t_end_s=20.0, settle_window_s=0.5, settle_stop=1, **params)
    if settles:
        assert full["t_settled_s"] < 10.0 and full["invalid_reason"] != "not_settled"
        # The early run is the same run up to where it stops: it settled at the same time, its window
        # opened where that was seen and lasted two settle windows.
        assert early["t_settled_s"] == full["t_settled_s"]
        assert abs(early["t_final_s"] - (early["win_start_s"] + 1.0)) < 0.02
        assert abs(early["settle_saved_s"] - (20.0 - early["t_final_s"])) < 1e-9 and early["settle_saved_s"] > 5.0
        assert early["regime"] == full["regime"]
        assert abs(early["win_amp_mean_m"] / full["win_amp_mean_m"] - 1) < 0.02  # the same settled state
    else:
        assert np.isnan(full["t_settled_s"]) and full["invalid_reason"] == "not_settled" and not full["valid"]
        assert early["t_final_s"] == 20.0 and early["settle_saved_s"] == 0.0


def test_a_case_that_moves_on_within_its_early_window_runs_on_as_if_it_had_never_stopped():
    """Rolling at 12 Hz and mu 0.3 agrees over three 0.2-s windows by 0.8 s, so settle_stop opens its
    window there to stop at 1.2 s; the next window disagrees. The stop is then off and the window the
    configured one again: the row is the full run's (which settles for good at 1.6 s, after the
    window opened at 2 s would have let an early stop happen). Before the stop was cancelled, this
    case ended at 1.2 s labelled not_settled, its window metrics over 0.4 s of a moving state."""
    import math

    full = engine.simulate(mu=0.3, speed_hz=12.0, t_end_s=4.0, settle_window_s=0.2)
    early = engine.simulate(mu=0.3, speed_hz=12.0, t_end_s=4.0, settle_window_s=0.2, settle_stop=1)
    assert full["settled"] is True and 1.0 < full["t_settled_s"] < 2.0
    assert early["t_final_s"] == 4.0 and early["settle_saved_s"] == 0.0
    differ = [k for k, v in full.items() if k != "runtime_s" and not (
        v == early[k] or (isinstance(v, float) and math.isnan(v) and math.isnan(early[k])))]
    assert not differ


@pytest.mark.parametrize("t_settled, reason", [(1.5, "none"), (2.0, "none"), (2.5, "not_settled"), (np.nan, "not_settled")])
def test_a_case_that_settles_only_after_its_window_opened_is_not_settled(t_settled, reason):
    """Settled means settled before the window opened (at 2 s here): a window that holds the
    settling itself does not show the steady state, however it ends."""
    P, OUT, status = block([(OK, 0.0, 0.0)])
    OUT[:, METRIC_NAMES.index("settled")] = 1.0 if np.isfinite(t_settled) else 0.0
    OUT[:, METRIC_NAMES.index("t_settled_s")] = t_settled
    OUT[:, METRIC_NAMES.index("win_start_s")] = 2.0
    assert classify(P, OUT, status)["invalid_reason"][0] == reason


def test_settling_off_leaves_the_columns_neutral_and_bad_settings_are_refused():
    row = engine.simulate(t_end_s=1.0)
    assert row["settled"] is None and np.isnan(row["t_settled_s"]) and row["settle_saved_s"] == 0.0
    with pytest.raises(ValueError, match="settle_stop"):
        engine.simulate(settle_stop=1)
    with pytest.raises(ValueError, match="stop_speed_ratio"):
        engine.simulate(drive="motor", settle_window_s=0.5, stop_speed_ratio=2.0)


def test_a_speed_target_in_hz_is_the_same_target():
    ratio = engine.simulate(drive="motor", ring=0, t_end_s=8.0, stop_speed_ratio=4.0)
    hz = engine.simulate(drive="motor", ring=0, t_end_s=8.0, stop_speed_hz=4.0 * ratio["omega_c_hz"])
    assert hz["target_reached"] == 1.0 and abs(hz["t_final_s"] - ratio["t_final_s"]) < 1e-3
    with pytest.raises(ValueError, match="once"):
        engine.simulate(drive="motor", stop_speed_ratio=4.0, stop_speed_hz=9.0)


def _beam_whirl_modes(E, d, L, rho, tip_mass, j_d, j_p, spin_hz, n=80, pinned=False):
    """Whirl frequencies (Hz, forward > 0, backward < 0) of a shaft clamped at the motor with a disk at
    its end: an independent finite-element model (Hermite-cubic beam elements, consistent mass; the
    disk's mass, diametral inertia and gyroscopic term at the tip), in the complex coordinate
    u = w_x + i w_y, M u'' - i Omega G u' + K u = 0, solved as a first-order eigenproblem."""
    import math

    inertia, area = math.pi * d**4 / 64, math.pi * d**2 / 4
    le, ei, rho_a = L / n, E * inertia, rho * area
    k = ei / le**3 * np.array([[12, 6 * le, -12, 6 * le], [6 * le, 4 * le**2, -6 * le, 2 * le**2],
                               [-12, -6 * le, 12, -6 * le], [6 * le, 2 * le**2, -6 * le, 4 * le**2]])
    m = rho_a * le / 420 * np.array([[156, 22 * le, 54, -13 * le], [22 * le, 4 * le**2, 13 * le, -3 * le**2],
                                     [54, 13 * le, 156, -22 * le], [-13 * le, -3 * le**2, -22 * le, 4 * le**2]])
    size = 2 * (n + 1)
    K, M, G = np.zeros((size, size)), np.zeros((size, size)), np.zeros((size, size))
    for e in range(n):
        K[2 * e:2 * e + 4, 2 * e:2 * e + 4] += k
        M[2 * e:2 * e + 4, 2 * e:2 * e + 4] += m
    M[-2, -2] += tip_mass
    M[-1, -1] += j_d
    G[-1, -1] = j_p
    keep = [i for i in range(2, size) if not (pinned and i == size - 2)]  # clamped: w = w' = 0 at the motor
    K, M, G = (A[np.ix_(keep, keep)] for A in (K, M, G))
    omega = 2 * math.pi * spin_hz
    z = np.zeros_like(K)
    state = np.block([[z, np.eye(len(K))], [-np.linalg.solve(M, K), np.linalg.solve(M, 1j * omega * G)]])
    return np.sort((np.linalg.eigvals(state) / 1j).real) / (2 * math.pi)


@pytest.mark.parametrize("spin_hz", [0.0, 2.29, 6.0, 12.0])
def test_the_models_frequency_limit_is_the_shaft_and_disks_coupled_mode(spin_hz):
    """From the rig's geometry, not the engine's k_b: an 8 x 620 mm steel shaft (E = 200 GPa gives
    Table 1's k_b), clamped at the motor, with the 100 x 40 mm disk at its end, against a finite-element
    beam; backward whirl lowers the mode, forward whirl raises it."""
    import math

    from engine.cases import param_vector, resolve_params
    from engine.metrics.limits import coupled_mode_hz

    E, d, L, rho = 200e9, 8e-3, 0.620, 7850.0
    assert 3 * E * math.pi * d**4 / 64 / L**3 == pytest.approx(506.1, rel=1e-3)  # Table 1's k_b
    m_d, r_d, h = 2.5, 0.05, 0.04
    j_d, j_p = m_d * (3 * r_d**2 + h**2) / 12, m_d * r_d**2 / 2
    modes = _beam_whirl_modes(E, d, L, rho, m_d + 0.03, j_d, j_p, spin_hz)
    forward, backward = modes[modes > 0.5], -modes[modes < -0.5][::-1]
    assert forward[0] == pytest.approx(math.sqrt(506.1 / 2.53) / (2 * math.pi), rel=0.02)  # the mode the model keeps
    assert resolve_params({})["shaft_mass_kg"] == pytest.approx(rho * math.pi * d**2 / 4 * L, rel=1e-3)
    p = param_vector(resolve_params({}))
    back = coupled_mode_hz(p[None, :], spin_hz, True)[0]
    fwd = coupled_mode_hz(p[None, :], spin_hz, False)[0]
    # 1e-3: the FE model's discretisation error at 80 elements is below 1e-4 for this mode.
    assert back == pytest.approx(backward[1], rel=1e-3) and fwd == pytest.approx(forward[1], rel=1e-3)
    assert back <= fwd and (back < fwd) == (spin_hz > 0)
    pinned = _beam_whirl_modes(E, d, L, rho, m_d + 0.03, j_d, j_p, spin_hz, pinned=True)
    assert back == pytest.approx(-pinned[pinned < -0.5][::-1][0], abs=0.1)  # the heavy disk is nearly a node


def test_the_models_frequency_limit_for_the_paper_rig_and_its_branch():
    """46.5 Hz at rest, 41.1 Hz backward and 52.2 Hz forward at 12 Hz (docs/closed_forms.md, section 5);
    a case takes the branch of its window's whirl and its spin, the backward one without a whirl."""
    from engine.cases import param_vector, resolve_params
    from engine.metrics.limits import model_frequency_limit_hz
    from engine.metrics.online import M_SPEED_MEAN_HZ, M_WHIRL_FREQ_HZ, N_METRICS

    p = param_vector(resolve_params({}))
    out = np.zeros((4, N_METRICS))
    out[:, M_SPEED_MEAN_HZ] = [0.0, 12.0, 12.0, 12.0]
    out[:, M_WHIRL_FREQ_HZ] = [0.0, -20.0, 20.0, np.nan]
    limit = model_frequency_limit_hz(np.tile(p, (4, 1)), out)
    assert limit == pytest.approx([46.5, 41.1, 52.2, 41.1], abs=0.05)
    softer = param_vector(resolve_params({"shaft_mass_kg": 1.0, "J_d": 1e-1}))  # a heavier shaft, a thicker disk
    assert model_frequency_limit_hz(softer[None, :], out[:1])[0] < 15.0


def test_a_cell_whirling_beyond_the_models_frequencies_is_flagged_and_the_limit_can_be_set():
    rolling = engine.simulate(mu=0.2, gap_mm=0.9, speed_hz=5.0, t_end_s=3.0, K_c=1e9)
    assert rolling["regime"] == "backward_rolling" and abs(rolling["whirl_freq_hz"]) > 200
    assert not rolling["in_model_range"] and rolling["valid"]  # a flag of its own, beside validity
    free = engine.simulate(mu=0.2, gap_mm=2.0, speed_hz=1.0, t_end_s=1.0)
    assert free["regime"] == "no_contact" and free["in_model_range"]
    loose = engine.simulate(mu=0.2, gap_mm=0.9, speed_hz=5.0, t_end_s=3.0, K_c=1e9,
                            thresholds={"model_max_hz": 1000.0})
    assert loose["in_model_range"]


def test_a_flexible_ring_beyond_its_supports_travel_is_invalid():
    given = dict(ring="flexible", k_s=1e5, c_s=10.0, mu=0.3, gap_mm=0.9, speed_hz=5.0, t_end_s=2.0, K_c=1e8,
                 integrator="auto", rtol=1e-8, atol_pos=1e-13, atol_vel=1e-10)
    loose = engine.simulate(**given, ring_travel_m=1.0)
    assert loose["ring_amp_max_m"] > 1e-3
    tight = engine.simulate(**given, ring_travel_m=0.5 * loose["ring_amp_max_m"])
    assert tight["invalid_reason"] == "ring_travel" and not tight["valid"]
    assert loose["invalid_reason"] != "ring_travel"
    with pytest.raises(ValueError, match="'ring_travel_m' is ignored under ring = 'fixed'"):
        engine.simulate(ring_travel_m=0.01, t_end_s=0.1)

"""Time where the model vouches: a case that has left the model's frequency range stops there
(``stop_beyond_model_s``), the dry run's estimate, and the progress line's ETA."""
import io
import math
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

import engine
import engine.cases
import engine.model.state
from engine.metrics.limits import coupled_mode_hz
from engine.metrics.online import METRIC_NAMES, N_METRICS
from engine.sweep.estimate import CostModel, interleaved, sample_costs, spread_rows
from engine.sweep.progress import Progress
from engine.sweep.stop_bench import comparison_lines, stop_comparison, without_stop

#: The rigid steel ring's map's solver (sweeps/rigid_ring.toml): a cell there rolls backward at hundreds of Hz.
RIGID = dict(K_c=1e9, contact_model="consistent", integrator="auto", rtol=1e-8, atol_pos=1e-13, atol_vel=1e-10,
             window_start_fraction=0.5)


def test_a_rolling_cell_stops_beyond_the_range_with_the_label_of_the_full_run():
    full = engine.simulate(mu=0.3, gap_mm=0.9, speed_hz=6.0, t_end_s=2.0, **RIGID)
    stopped = engine.simulate(mu=0.3, gap_mm=0.9, speed_hz=6.0, t_end_s=2.0, stop_beyond_model_s=0.4, **RIGID)
    assert math.isnan(full["beyond_model_stop_s"]) and not full["in_model_range"]
    assert full["regime"] == stopped["regime"] == "backward_rolling"
    stop = stopped["beyond_model_stop_s"]
    assert stop == stopped["t_final_s"] < 1.0  # 0.70 s: the whirl is beyond the limit from 0.1 s on
    # Judged over the stretch it stopped on: at least the hold, and beyond the row's own limit.
    assert stop - stopped["win_start_s"] >= 0.4
    assert stopped["range_freq_hz"] > stopped["model_max_hz"] and not stopped["in_model_range"]
    # The whirl at the exit from the range is the rolling whirl of the full run's window (within 1 %:
    # the torsion's start-up transient still decays).
    assert stopped["whirl_freq_hz"] == pytest.approx(full["whirl_freq_hz"], rel=1e-2)
    # What it measured until then stands: the largest force of the run is the start-up's.
    assert stopped["fn_max_n"] > 0.0 and stopped["torsion_max_rad"] > 0.0


@pytest.mark.parametrize("cell, regime", [
    (dict(mu=0.05, gap_mm=0.5, speed_hz=12.0), "backward_rolling"),  # bounces at 460 Hz, then rolls from 1 s
    (dict(mu=0.225, gap_mm=0.7, speed_hz=1.6437518295172258), "impacting"),  # rolls from 3.6 s, in its window
])
def test_a_cell_that_closes_into_rolling_keeps_the_label_of_the_full_run(cell, regime):
    """Stopped on the first stretch beyond the range, the first was labelled impacting at 0.8 s: its
    stretch was bouncing into rolling, not steady.  The second (a cell of sweeps/rigid_ring.toml, at its
    grid's speed) rolls from 3.6 s, inside its window [2, 4] s, which holds the passage: stopped on the
    rolling at 3.97 s, it was labelled backward_rolling."""
    full = engine.simulate(t_end_s=4.0, **cell, **RIGID)
    stopped = engine.simulate(t_end_s=4.0, stop_beyond_model_s=0.4, **cell, **RIGID)
    assert full["regime"] == stopped["regime"] == regime


@pytest.mark.parametrize("given", [
    *(dict(mu=0.1, speed_hz=2.3, t_end_s=1.0, integrator=name) for name in ("rkf45", "dop853", "rodas4", "bdf", "auto")),
    dict(rig="paper", contact_model="consistent", mu=0.3, speed_hz=12.0, t_end_s=4.0, integrator="auto"),
])
def test_a_case_that_never_leaves_the_range_is_bit_for_bit_the_same(given):
    """Table 1's rotor impacting at 2.3 Hz under every integrator, and the rig's dry whip (its ring on its
    base whirling at 23 Hz, under the flagship's integrator): inside the range, a row with the stop is
    the row without it."""
    off = engine.simulate(**given)
    on = engine.simulate(stop_beyond_model_s=0.4, **given)
    assert off["in_model_range"] and math.isnan(on["beyond_model_stop_s"])
    for name in METRIC_NAMES:
        assert off[name] == on[name] or (off[name] != off[name] and on[name] != on[name]), name


def test_a_run_up_stopped_beyond_the_range_is_beyond_model_not_short():
    given = dict(drive="motor", torque_scale=0.3, mu=0.3, gap_mm=0.9, stop_speed_ratio=4.0, t_end_s=14.0, **RIGID)
    stopped = engine.simulate(stop_beyond_model_s=0.4, **given)
    assert stopped["runup_outcome"] == "beyond_model" and stopped["invalid_reason"] != "short"
    assert stopped["target_reached"] is False and stopped["t_final_s"] == stopped["beyond_model_stop_s"]
    # It keeps what it measured on the way: the rub's drag on the motor and the run's peaks.
    assert stopped["speed_drop_max_hz"] > 0.0 and stopped["peak_amp_m"] > 0.0


def test_the_kernels_limit_is_the_rows_limit_bit_for_bit(vectors, rng):
    """The stop holds a case against the same coupled mode its row reports (engine.metrics.modes)."""
    from engine._jit import entry
    from engine.metrics.modes import case_mode_hz

    mode = entry(case_mode_hz)
    for _ in range(50):
        p, _ = vectors({"k_b": float(rng.uniform(1e3, 1e5)), "shaft_length_m": float(rng.uniform(0.2, 1.0)),
                        "shaft_mass_kg": float(rng.uniform(0.05, 1.0)), "J_d": float(rng.uniform(1e-4, 1e-2))})
        spin, backward = float(rng.uniform(0.0, 30.0)), bool(rng.integers(2))
        assert mode(p, spin, backward) == coupled_mode_hz(p[None, :], spin, backward)[0]


@pytest.mark.parametrize("given, words", [
    (dict(stop_beyond_model_s=-0.5), "'stop_beyond_model_s' must be 0 (off) or in [0.1, 1e4] s, got -0.5"),
    (dict(stop_beyond_model_s=1e-6), "must be 0 (off) or in [0.1, 1e4] s"),
    (dict(stop_beyond_model_s=float("nan")), "'stop_beyond_model_s' must be finite"),
    (dict(stop_beyond_model_s=5.0), "t_end_s + hold_s = 5.0 s, so none could stop"),
    (dict(stop_beyond_model_s=0.4, ring="none"), "ring = 'none' has no contact"),
])
def test_an_impossible_hold_is_refused_by_name(given, words):
    with pytest.raises(ValueError) as err:
        engine.simulate(**given)
    assert words in str(err.value)
    with pytest.raises(ValueError, match="give one of the two"):
        engine.simulate(stop_beyond_model_s=0.4, thresholds={"model_max_hz": 40.0})


@pytest.mark.parametrize("extra, key, words", [
    ('[fixed]\nring = "none"\n', "solver.stop_beyond_model_s", "no contact"),
    ("[classify]\nmodel_max_hz = 40.0\n", "classify.model_max_hz", "give one of the two"),
    ("", "solver.stop_beyond_model_s", "must be 0 (off) or in [0.1, 1e4] s, got -1"),
])
def test_a_config_with_a_hold_it_cannot_use_is_refused_and_nothing_is_written(tmp_path, extra, key, words):
    hold = "-1" if not extra else "0.4"
    path = tmp_path / "bad.toml"
    path.write_text(f'name = "bad"\n{extra}[solver]\nt_end_s = 2.0\nstop_beyond_model_s = {hold}\n'
                    f'[[grid]]\nname = "cs"\n[grid.axes]\nspeed_hz = [2.0, 3.0]\n')
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "engine", "sweep", str(path), "--out", str(out)],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert str(path) in proc.stderr and key in proc.stderr and words in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and not out.exists()


def test_every_shipped_map_stops_beyond_the_range():
    from engine.io.config import load_config

    holds = {"rigid_ring": 0.4, "friction_stiff": 0.4, "friction": 1.0, "dry_whip": 1.0, "paper_friction": 1.0,
             "boundary": 1.0, "onset": 1.0}
    for name, hold in holds.items():
        assert all(g.solver["stop_beyond_model_s"] == hold for g in load_config(f"sweeps/{name}.toml").grids), name


# The estimate and the ETA.

def test_spread_rows_cover_every_axis_from_the_first_rows():
    shape = (17, 6, 3)  # the flagship's run-up grid: gap and torque share a factor
    order = spread_rows(shape)
    assert sorted(order) == list(range(17 * 6 * 3)) and spread_rows(shape) == order
    levels = np.unravel_index(order[:17], shape)
    assert [len(set(axis)) for axis in levels] == [17, 6, 3]
    pairs = {(g, t) for g, t in zip(*np.unravel_index(order[:36], shape)[1:])}
    assert len(pairs) >= 15  # of 18: no two axes are tied


def test_the_blocks_run_in_an_order_that_samples_every_grid():
    from engine.sweep.grid import Block

    blocks = [Block(i, 0 if i < 51 else (1 if i < 58 else 2), 0, 1, 0) for i in range(68)]  # the flagship's
    order = interleaved(blocks)
    assert sorted(b.index for b in order) == list(range(68))
    for k in range(1, 69):
        for grid, n in ((0, 51), (1, 7), (2, 10)):
            assert abs(sum(b.grid == grid for b in order[:k]) - k * n / 68) <= 1.0


def test_a_sample_of_every_case_gives_the_run_exactly_and_a_budget_stops_it():
    costs = [[0.01 * (i + 1) for i in range(5)], [0.5, 0.1, 0.2]]
    estimate = sample_costs([5, 3], lambda grid, k: costs[grid][k], workers=2, overhead_s=1.0)
    assert estimate.timed == 8  # every case: the estimate is the run's own kernel time, shared by two
    assert estimate.seconds == pytest.approx(sum(map(sum, costs)) / 2 + 1.0)
    assert estimate.low == pytest.approx(estimate.seconds) == pytest.approx(estimate.high)
    now = [0.0]

    def slow(grid, k):  # each case takes its cost, but the clock a whole second
        now[0] += 1.0
        return 0.01

    tight = sample_costs([10_000, 10_000], slow, workers=1, clock=lambda: now[0])
    assert tight.timed < 100 and tight.spent_s <= 0.04 * tight.high + 1.0 + 1e-9


def test_the_eta_counts_the_cost_of_what_is_left():
    now = [0.0]
    bar = Progress(30, stream=io.StringIO(), clock=lambda: now[0], cost=CostModel.of([10, 20]))
    now[0] = 30.0  # the start-up (compiling the kernels) is not the run's pace
    bar.start()
    assert "ETA --:--" in bar.line()
    now[0] = 40.0
    bar.update(5, 0, grid=0, kernel_s=20.0)  # 4 s a case, 2 kernel-seconds finished each second
    # Left: 5 cases of grid 0 at 4 s, and 20 of grid 1 at the mean of all so far (4 s): 100 kernel-s.
    assert bar.eta_s() == pytest.approx(100.0 / 2.0)
    now[0] = 50.0
    bar.update(10, 0, grid=1, kernel_s=1.0)  # grid 1's cases are cheap after all: 0.1 s
    assert bar.eta_s() == pytest.approx((5 * 4.0 + 10 * 0.1) / (21.0 / 20.0))
    assert "ETA 00:20" in bar.line()


# The comparison python -m engine.bench --stop writes into docs/performance.md.

def _map(regimes, stops, outcome="none"):
    n = len(regimes)
    return pd.DataFrame({"grid": ["cs"] * n, "mu": np.linspace(0.0, 0.4, n), "gap_m": 1e-3, "speed_hz": 6.0,
                         "torque_scale": 1.0, "regime": regimes, "runup_outcome": outcome,
                         "beyond_model_stop_s": stops, "in_model_range": [s != s for s in stops],
                         "backward_onset_s": 0.3, "win_contact_fraction": 1.0, "win_start_s": 0.6, "t_final_s": 1.0,
                         "slip_ratio": 0.05, "valid": True})


def test_the_comparison_says_what_its_numbers_are():
    without = _map(["backward_rolling", "impacting", "no_contact"], [np.nan] * 3)
    without.loc[1, "win_contact_fraction"] = 0.6
    with_stop = _map(["backward_rolling", "backward_rolling", "no_contact"], [0.7, 2.9, np.nan])
    c = stop_comparison(without, with_stop, 200.0, 30.0)
    assert c["same_constant_speed"] == 2 and c["stopped_constant_speed"] == 2 and len(c["changed_cells"]) == 1
    text = "\n".join(comparison_lines(c, "rigid_ring"))
    assert "0.150x the wall time** (at most a fifth)" in text and "**2 of 3 (66.7 %)**" in text
    assert "held its passage into rolling (contact share 0.60 over it)" in text
    slower = "\n".join(comparison_lines(stop_comparison(without, with_stop, 100.0, 30.0), "rigid_ring"))
    assert "(more than a fifth)" in slower
    assert "stop_beyond_model_s = 0.0" in without_stop("[solver]\nstop_beyond_model_s = 0.4   # why\n")
    with pytest.raises(ValueError, match="nothing to compare"):
        without_stop("[solver]\nt_end_s = 4.0\n")


def test_docs_performance_holds_the_comparison_the_command_wrote():
    from engine.sweep.stop_bench import BEGIN, END

    page = open("docs/performance.md").read()
    section = page.split(BEGIN, 1)[1].split(END, 1)[0]
    assert "`sweeps/rigid_ring.toml` with its `stop_beyond_model_s`" in section and "Constant speed:" in section


def test_n_metrics_counts_the_stop_column():
    assert METRIC_NAMES[-1] == "beyond_model_stop_s" and N_METRICS == len(METRIC_NAMES)


def test_a_stopped_replica_counts_as_its_label_says():
    """An ensemble's survival data and the boundary search's p_backward read a stopped case by its
    stretch's label: backward there is switched (where it began, if the onset rule saw no onset), and
    anything else is censored at the stop."""
    from engine.analysis import cell_survival
    from engine.sweep.boundary import predicate_value

    cell = pd.DataFrame({"backward_onset_s": [np.nan, 0.3, 0.2, np.nan], "t_final_s": [4.0, 4.0, 0.9, 1.1],
                         "beyond_model_stop_s": [np.nan, np.nan, 0.9, 1.1], "win_start_s": [2.0, 2.0, 0.4, 0.6],
                         "whirl_direction": ["forward", "backward", "forward", "backward"]})
    times, switched = cell_survival(cell)
    assert list(switched) == [False, True, False, True] and list(times) == [4.0, 0.3, 0.9, 0.6]
    labels = {"backward_censored": [False, True], "whirl_direction": ["forward", "backward"],
              "beyond_model_stop_s": [0.9, 1.2], "valid": [True, True], "regime": ["impacting", "backward_rolling"]}
    assert [predicate_value("p_backward", labels, 0, i) for i in (0, 1)] == ["not_backward", "backward"]


def test_the_sweeps_last_line_counts_the_cases_stopped_beyond_the_range(tmp_path):
    from engine.sweep.run import SweepResult

    result = SweepResult(tmp_path, 10, 10, 0, {"ok": 10}, 2.0, 3.0, 0.5, 4)
    assert "10 computed, 4 stopped beyond the model's range" in result.summary("m")
    assert "stopped beyond" not in SweepResult(tmp_path, 10, 10, 0, {"ok": 10}, 2.0, 3.0, 0.5, 0).summary("m")


def test_a_stopped_case_is_out_of_range_by_its_row_whatever_its_window_says():
    """The stop holds its stretch against the exact limit, so a stopped row is beyond by its own numbers;
    classify says so of the stop itself as well (a case stopped beyond the range is never in it)."""
    from engine.integrator.status import OK
    from engine.metrics.classify import classify

    p = engine.cases.param_vector(engine.cases.resolve_params({}))
    P = np.stack([p, p])
    OUT = np.zeros((2, N_METRICS))
    OUT[:, METRIC_NAMES.index("speed_mean_hz")] = 6.0
    OUT[:, METRIC_NAMES.index("whirl_freq_hz")] = -10.0  # well inside the range
    OUT[:, METRIC_NAMES.index("t_final_s")] = 1.0
    OUT[:, METRIC_NAMES.index("win_start_s")] = 0.5
    OUT[:, METRIC_NAMES.index("beyond_model_stop_s")] = [np.nan, 1.0]
    OUT[:, METRIC_NAMES.index("target_reached")] = np.nan
    OUT[:, METRIC_NAMES.index("settled")] = np.nan
    assert list(classify(P, OUT, np.array([OK, OK]))["in_model_range"]) == [True, False]


def _stop_record(whirl_hz, share, spin_hz=6.0, length=0.5):
    """``acc`` with a stop window of ``length`` s from t = 1 s whirling at ``whirl_hz`` at spin ``spin_hz``,
    in contact ``share`` of it, and a configured window from 0.5 s of the same spin in contact half the time."""
    from engine.metrics import online as M

    acc = np.zeros(M.N_ACC)
    for w, t0, contact in ((M.STOP_WINDOW, 1.0, share), (M.MAIN_WINDOW, 0.5, 0.5)):
        acc[w + M.W_T0], acc[w + M.W_STARTED], acc[w + M.W_TIME] = t0, 1.0, length
        acc[w + M.W_PSI] = 2 * np.pi * whirl_hz * length
        acc[w + M.W_THETA0] = 0.0
        acc[w + M.W_CONTACT_TIME] = contact * length
    y = np.zeros(8)
    y[engine.model.state.I_THETA] = 2 * np.pi * spin_hz * length
    return acc, y


def test_the_stop_judges_its_window_whole_against_the_rows_limit():
    from engine._jit import entry
    from engine.metrics.online import _stop_window_beyond

    beyond = entry(_stop_window_beyond)
    p = engine.cases.param_vector(engine.cases.resolve_params({}))  # Table 1: 45.5 Hz backward at 6 Hz
    limit = coupled_mode_hz(p[None, :], 6.0, True)[0]
    for whirl, expected in ((-0.9 * limit, False), (-1.1 * limit, True), (0.9 * limit, False)):
        acc, y = _stop_record(whirl, 1.0)
        assert beyond(acc, 1.5, y, False, p) is expected, whirl


def test_a_set_speed_stop_needs_its_window_to_agree_with_the_stretch():
    from engine._jit import entry
    from engine.metrics.online import _windows_agree

    agree = entry(_windows_agree)
    assert agree(_stop_record(-300.0, 0.52)[0])  # shares 0.50 and 0.52: one motion
    assert not agree(_stop_record(-300.0, 1.0)[0])  # the window holds the passage, the stretch the rolling

"""No figure hides what it shows: no two labels overlap, none runs off the figure, and no legend
sits over a panel's data, checked from the drawn artists' bounding boxes."""
import itertools

import numpy as np
import pandas as pd
import pytest
from matplotlib.text import Text

from engine import plots


def _drawn_texts(fig) -> list[Text]:
    """The texts a reader sees: the figure's, each axes' titles, labels, annotations and legend, and
    the tick labels of the ticks inside the view (an axis keeps spare tick labels it does not draw)."""
    texts = [*fig.texts, *(t for legend in fig.legends for t in [*legend.get_texts(), legend.get_title()])]
    for ax in fig.axes:
        if not ax.get_visible():
            continue
        texts += [ax.title, ax._left_title, ax._right_title, ax.xaxis.label, ax.yaxis.label, *ax.texts]
        if ax.get_legend() is not None:
            texts += [*ax.get_legend().get_texts(), ax.get_legend().get_title()]
        for axis in (ax.xaxis, ax.yaxis):
            lo, hi = sorted(axis.get_view_interval())
            for tick in [*axis.get_major_ticks(), *axis.get_minor_ticks()]:
                if lo - 1e-12 * abs(hi - lo) <= tick.get_loc() <= hi + 1e-12 * abs(hi - lo):
                    texts += [tick.label1, tick.label2]
    return [t for t in dict.fromkeys(texts) if t.get_visible() and t.get_text().strip()]


def clashes(fig) -> list[str]:
    """What a reader could not read on ``fig``: overlapping texts, texts off the figure, legends over
    an axes' data area."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    page = fig.bbox.padded(1.0)
    boxes = [(t, t.get_window_extent(renderer)) for t in _drawn_texts(fig)]
    problems = [f"off the figure: {t.get_text()!r}" for t, box in boxes
                if not (page.x0 <= box.x0 and box.x1 <= page.x1 and page.y0 <= box.y0 and box.y1 <= page.y1)]
    for (a, box_a), (b, box_b) in itertools.combinations(boxes, 2):
        if box_a.overlaps(box_b):
            problems.append(f"overlap: {a.get_text()!r} and {b.get_text()!r}")
    panels = [ax for ax in fig.axes if ax.get_visible() and not hasattr(ax, "_colorbar")]
    legends = [*fig.legends, *(ax.get_legend() for ax in fig.axes if ax.get_legend() is not None)]
    for legend, ax in itertools.product(legends, panels):
        if legend.get_window_extent(renderer).overlaps(ax.get_window_extent(renderer)):
            problems.append(f"a legend over the data of {ax.get_title()!r}")
    return problems


def _map(n_gaps: int = 3) -> pd.DataFrame:
    """A constant-speed map over mu, a log-spaced speed and the gap, each regime and each mark."""
    mu, speed, gap = np.meshgrid(np.linspace(0, 0.4, 9), np.geomspace(1.0, 12.0, 8),
                                 np.linspace(0.5e-3, 2e-3, n_gaps), indexing="ij")
    mu, speed, gap = mu.ravel(), speed.ravel(), gap.ravel()
    backward = (mu > 0.1) & (speed > 2.3)
    regime = np.where(backward, "backward_rolling", np.where(speed > 1.5, "impacting", "no_contact"))
    return pd.DataFrame({
        "mu": mu, "speed_hz": speed, "gap_m": gap, "regime": regime, "omega_c_hz": 2.25,
        "whirl_direction": np.where(backward, "backward", np.where(speed > 1.5, "forward", "none")),
        "whirl_ratio": np.where(backward, -60.0 * speed / 12.0, 1.0), "win_amp_max_m": gap * (1 + mu),
        "dev_roll_fn": np.where(backward, mu - 0.2, np.nan), "valid": ~((mu == 0.4) & (speed == 1.0)),
        "in_model_range": ~(backward & (speed > 6.0)), "within_rig_limits": ~(backward & (speed > 9.0))})


def _trajectory(spin_hz: float = 2.0, whirl_hz: float = -200.0, t_end: float = 2.0) -> pd.DataFrame:
    """A rolling-like orbit: a strong backward line far from the spin's 1X lines, whose names would
    otherwise sit on one another."""
    t = np.linspace(0.0, t_end, 20_001)
    x, y = 0.9e-3 * np.cos(2 * np.pi * whirl_hz * t), 0.9e-3 * np.sin(2 * np.pi * whirl_hz * t)
    return pd.DataFrame({"t_s": t, "x_m": x, "y_m": y, "r_m": np.hypot(x, y), "fn_n": 1e3 + 0 * t,
                         "omega_rad_s": 2 * np.pi * spin_hz + 0 * t, "psi_dot_rad_s": 2 * np.pi * whirl_hz + 0 * t})


def _runup_curves():
    speed = np.linspace(0.1, 13.0, 400)
    curves = pd.concat([pd.DataFrame({"torque_scale": s, "speed_hz": speed,
                                      "r_m": 1e-3 * (1 + 8 * s) / (1 + (speed / 2.25 - 1) ** 2)})
                        for s in (0.01, 0.03, 0.1, 0.3, 1.0)])
    peaks = pd.DataFrame({"torque_scale": [0.01, 1.0], "peak_speed_hz": [2.5, 4.0], "peak_amp_m": [8e-3, 1e-3]})
    return curves, peaks


def _survival():
    from engine.analysis import kaplan_meier

    rng = np.random.default_rng(1)
    return pd.concat([kaplan_meier(rng.uniform(0, 2, 40), rng.uniform(0, 1, 40) < share).assign(cell=f"μ = {mu:g}")
                      for mu, share in ((0.1, 0.3), (0.2, 0.6), (0.3, 0.9))], ignore_index=True)


def _probabilities():
    cells = _map()
    return cells.assign(p_backward=np.clip(cells["mu"] * 2.5 * (cells["speed_hz"] > 2), 0, 1))


FIGURES = {
    "survival curves": lambda: plots.survival_curves(_survival(), 2.0, title="three cells"),
    "faceted probability map": lambda: plots.faceted(plots.probability_map, _probabilities(), "mu", "speed_hz",
                                                     "gap_m"),
    "faceted regime map": lambda: plots.faceted(plots.regime_map, _map(), "mu", "speed_hz", "gap_m"),
    "faceted signed metric": lambda: plots.faceted(plots.metric_map, _map(), "mu", "speed_hz", "gap_m",
                                                   metric="whirl_ratio"),
    "deviation with missing cells": lambda: plots.metric_map(_map(1), "mu", "speed_hz", "dev_roll_fn"),
    "amplitude in mm": lambda: plots.metric_map(_map(1), "mu", "speed_hz", "win_amp_max_m"),
    "run-up curves over close gaps": lambda: plots.runup_curves(
        *_runup_curves()[:1], 2.25, peaks=_runup_curves()[1], gaps_m=(0.5e-3, 0.7e-3, 0.9e-3, 1.2e-3, 1.6e-3, 2e-3)),
    "case figure, 1X lines close": lambda: plots.case_figure(
        _trajectory(), {"regime": "backward_rolling", "whirl_direction": "backward", "contact_regime": "full_rub",
                        "status": "ok", "valid": True, "in_model_range": False, "range_freq_hz": 200.0,
                        "model_max_hz": 46.0, "within_rig_limits": False, "rig_limit": "shaft_torsion",
                        "invalid_reason": "none", "win_start_s": 0.5}, 0.9e-3),
}


@pytest.mark.parametrize("name", FIGURES)
def test_no_label_overlaps_another_or_leaves_the_figure_and_no_legend_covers_data(name):
    fig = FIGURES[name]()
    assert clashes(fig) == []


def test_the_check_sees_a_legend_over_data_and_labels_on_one_another():
    """The check above fails where it should: the run-up figure as it was, legend inside the axes
    and the close gaps' names on one another."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(layout="constrained")
    ax.plot([0, 1], [0, 1], label="a curve")
    ax.legend(loc="center")
    for gap in (0.5, 0.51):
        ax.annotate(f"{gap:g} mm", xy=(1.0, gap), xycoords=("axes fraction", "data"), ha="right")
    problems = clashes(fig)
    assert any(p.startswith("a legend over the data") for p in problems)
    assert "overlap: '0.5 mm' and '0.51 mm'" in problems


def test_the_spectrum_stacks_the_names_of_close_lines_and_marks_the_models_limit():
    fig = FIGURES["case figure, 1X lines close"]()
    spectrum_ax = next(ax for ax in fig.axes if ax.get_xlabel().startswith("frequency"))
    names = {t.get_text(): t for t in spectrum_ax.texts}
    assert {"+1X", "-1X", "model max"} <= set(names)
    assert names["+1X"].xyann[1] != names["-1X"].xyann[1]  # 4 Hz apart on a 260 Hz wide axis: one above the other
    limit = [line.get_xdata()[0] for line in spectrum_ax.lines if line.get_linestyle() == "--"]
    assert -46.0 in limit  # the backward whirl's side

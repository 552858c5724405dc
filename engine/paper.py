"""``make paper``: the paper's cases with both contact models, and an honest report.

Writes ``results/paper/report.md`` and its figures.  Every number in the report comes from
the simulations run here; the explanations of the disagreements cite them.
"""
from __future__ import annotations

import argparse
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from .analysis import ONSET_RESOLUTION_S, is_one_draw, reproduces_dry_whip, window_start
from .api import simulate
from . import rig
from .calibration import runup_peak_ratio
from .model.params import DEFAULTS
from .model.rotor import J_M_CALIBRATED
from .io.report import read_map

MODELS = ("consistent", "paper")
#: Fig. 5's first-passage peaks, as ratios to the paper's omega_c = 2.29 Hz.
PAPER_PEAKS = {0.01: 1.16, 0.1: 1.53, 1.0: 3.10}
RECORD_DT = 2.5e-4  # s: the full spectrum must reach the rolling whirl (hundreds of Hz)
OMEGA_C_MODEL_HZ = math.sqrt(DEFAULTS["k_b"] / (DEFAULTS["m_d"] + DEFAULTS["m_e"])) / (2 * math.pi)
#: The experiment's rotor: its 9.3 g unbalance (paper, section 4.3), and its conditions at 12 Hz, dry
#: (Case "exp_12hz"), which the dry-whip study runs with a flexible ring.
EXPERIMENT_M_E = rig.EXPERIMENT_M_E
EXPERIMENT_12HZ = dict(m_e=EXPERIMENT_M_E, speed_hz=rig.DRY_SPEED_HZ, mu=rig.DRY_MU, gap_mm=0.9)
#: The rig's backward whirl at 12 Hz, dry: 23 Hz, with slip (paper, section 4.3; ``engine.rig``).
MEASURED_WHIP_HZ = rig.DRY_WHIP_HZ


@dataclass
class Case:
    key: str
    figure: str
    title: str
    params: dict
    t_end_s: float
    paper_direction: str | None = None  # "forward" / "backward"
    paper_freq_hz: float | None = None  # measured whirl frequency (magnitude)
    results: dict = field(default_factory=dict)  # model -> (row, traj)


def paper_cases(reduced: bool = False) -> list[Case]:
    """Fig. 6, Fig. 7 and the experiment; ``reduced`` shortens the runs (for the tests)."""
    short = 0.5 if reduced else 1.0
    fig7_t = 4.0 if reduced else 6.0  # backward whirl sets in after about 2 s at 2.29 Hz
    cases = [
        Case("fig6_mu0.01", "Fig. 6", "run-up, ring gap 0.9 mm, 100 % torque, mu = 0.01",
             dict(drive="motor", torque_scale=1.0, mu=0.01, gap_mm=0.9), 2.0 * short, "forward"),
        Case("fig6_mu0.2", "Fig. 6", "run-up, ring gap 0.9 mm, 100 % torque, mu = 0.2",
             dict(drive="motor", torque_scale=1.0, mu=0.2, gap_mm=0.9), 2.0 * short, "backward"),
    ]
    for mu, direction in ((0.01, "forward"), (0.2, "backward"), (0.3, "backward")):
        cases.append(Case(f"fig7_mu{mu}", "Fig. 7", f"constant speed 2.29 Hz, gap 0.9 mm, mu = {mu}",
                          dict(speed_hz=2.29, mu=mu, gap_mm=0.9), fig7_t, direction))
    cases += [
        Case("exp_7hz", "Sec. 4.3, 5", "experiment: m_e 9.3 g, gap 0.9 mm, 7 Hz, greased (mu = 0.01)",
             dict(m_e=EXPERIMENT_M_E, speed_hz=7.0, mu=0.01, gap_mm=0.9), 4.0 * short, "forward", 12.5),
        Case("exp_7hz_contact", "Sec. 4.3, 5", "the same, started touching the ring in forward whirl",
             dict(m_e=EXPERIMENT_M_E, speed_hz=7.0, mu=0.01, gap_mm=0.9, x0_mm=0.95, vy0_m_s=0.95e-3 * 2 * math.pi * 7.0),
             4.0 * short, "forward", 12.5),
        Case("exp_12hz", "Sec. 4.3, 5", "experiment: m_e 9.3 g, gap 0.9 mm, 12 Hz, dry (mu = 0.3)",
             dict(EXPERIMENT_12HZ), 4.0 * short, "backward", MEASURED_WHIP_HZ),
    ]
    return cases


#: The paper's own critical speed (Hz), the basis of its Fig. 5 ratios; the model's is sqrt(k_b/m1)/2pi.
PAPER_OMEGA_C_HZ = 2.29
#: How close a simulated number must come to the paper's to count as reproduced.
REPRODUCED_WITHIN = 0.05


def number_verdict(simulated: float, paper: float, within: float = REPRODUCED_WITHIN) -> str:
    """'reproduced' if ``simulated`` lies within ``within`` (relative) of ``paper``, else 'not reproduced'."""
    return "reproduced" if math.isfinite(simulated) and abs(simulated - paper) <= within * abs(paper) else \
        "not reproduced"


#: What a case that whirls the paper's way, but outside its contact model's validity, is called.
OUTSIDE_VALIDITY = "reproduced outside the model's validity"
#: ... and of a valid one whose whirl or impacts are faster than the planar model represents.
BEYOND_RANGE = "reproduced beyond the planar model's frequency range"


def direction_verdict(row: dict, paper_direction: str) -> str:
    """'reproduced' if the case ended ok whirling the way the paper says, is valid physics and lies
    within the planar model's frequency range; 'reproduced outside the model's validity (<reason>)'
    if it whirls that way but its cell is invalid (``invalid_reason``); 'reproduced beyond the
    planar model's frequency range (<frequencies>)' if valid but faster than ``model_max_hz``;
    else 'not reproduced'."""
    if row["status"] != "ok" or row["whirl_direction"] != paper_direction:
        return "not reproduced"
    if not row["valid"]:
        return f"{OUTSIDE_VALIDITY} ({_invalid_detail(row)})"
    if not row["in_model_range"]:
        return f"{BEYOND_RANGE} ({row['range_freq_hz']:.0f} Hz against model_max_hz {row['model_max_hz']:.1f} Hz)"
    return "reproduced"


def _invalid_detail(row: dict) -> str:
    if row["invalid_reason"] == "penetration":
        return f"penetration {row['pen_ratio']:.2f} gap"
    return str(row["invalid_reason"])


def agreement_cell(verdict: str) -> str:
    """The report's 'agrees?' cell for a direction verdict."""
    if verdict == "reproduced":
        return "yes"
    if verdict.startswith((OUTSIDE_VALIDITY, BEYOND_RANGE)):
        return "**" + verdict.replace("reproduced", "yes, but", 1) + "**"
    return "**no**"


def parting(traj_a: pd.DataFrame, traj_b: pd.DataFrame, tolerance_m: float = 1e-6) -> float:
    """The first sample time at which two recorded orbits differ by more than ``tolerance_m``
    (NaN if they never do over their common samples)."""
    n = min(len(traj_a), len(traj_b))
    gap = np.hypot(traj_a["x_m"].to_numpy()[:n] - traj_b["x_m"].to_numpy()[:n],
                   traj_a["y_m"].to_numpy()[:n] - traj_b["y_m"].to_numpy()[:n])
    apart = ~(gap <= tolerance_m)  # NaN (a diverged run's tail) counts as apart
    return float(traj_a["t_s"].to_numpy()[:n][np.argmax(apart)]) if apart.any() else math.nan


def run_cases(cases: list[Case], models=MODELS) -> list[Case]:
    for case in cases:
        for model in models:
            case.results[model] = simulate(contact_model=model, t_end_s=case.t_end_s, record=RECORD_DT, **case.params)
    return cases


def spectrum_lines(traj: pd.DataFrame, t_from: float) -> tuple[float, float, float, float]:
    """Strongest forward and backward lines of the full spectrum of x + iy: (f+, |a+|, f-, |a-|)."""
    part = traj[traj["t_s"] >= t_from]
    z = (part["x_m"] + 1j * part["y_m"]).to_numpy()
    if len(z) < 16 or not np.all(np.isfinite(z)):
        return (math.nan,) * 4
    z = (z - z.mean()) * np.hanning(len(z))
    dt = float(np.median(np.diff(part["t_s"])))
    amp = np.abs(np.fft.fft(z)) * 2 / len(z)
    freq = np.fft.fftfreq(len(z), dt)
    pos, neg = freq > 0.3, freq < -0.3
    ip, ineg = np.argmax(amp[pos]), np.argmax(amp[neg])
    return freq[pos][ip], amp[pos][ip], freq[neg][ineg], amp[neg][ineg]


def runaway_evidence(traj: pd.DataFrame) -> dict:
    """The final stretch of uninterrupted backward whirl before a run ended, and friction's power over it."""
    psi_dot = traj["psi_dot_rad_s"].to_numpy()
    finite = np.isfinite(psi_dot)
    forward = np.where(finite & (psi_dot >= 0))[0]
    start = forward[-1] + 1 if len(forward) else 0
    last = int(np.where(finite)[0][-1])
    if start >= last:
        return {}
    stretch = slice(start, last + 1)
    t = traj["t_s"].to_numpy()
    power = traj["friction_power_w"].to_numpy()[stretch]
    contact = traj["pen_m"].to_numpy()[stretch] > 0
    slip = traj["v_slip_m_s"].to_numpy()[stretch]
    info = {"t_s": float(t[start]), "r_m": float(traj["r_m"].iloc[start]), "t_end_s": float(t[last]),
            "r_end_m": float(traj["r_m"].iloc[last]), "mean_power_w": float(np.mean(power)),
            "contact_share": float(contact.mean())}
    reversed_ = contact & (slip < 0)
    if reversed_.any():
        info["t_reversal_s"] = float(t[start + int(np.argmax(reversed_))])
    return info


def _direction_cell(row: dict) -> str:
    if row["status"] != "ok":
        return f"**{row['status']}** at t = {row['t_final_s']:.2f} s"
    return f"{row['whirl_direction']} ({row['regime'].replace('_', ' ')}, whirl ratio {row['whirl_ratio']:+.2f})"


def _figure_orbits(cases: list[Case], path: Path, title: str) -> None:
    import matplotlib.pyplot as plt

    from . import plots
    from .figures import save_figure

    fig, axes = plt.subplots(len(MODELS), len(cases), figsize=(4.4 * len(cases), 7.6), layout="constrained",
                             squeeze=False)
    for j, case in enumerate(cases):
        for i, model in enumerate(MODELS):
            row, traj = case.results[model]
            gap = case.params.get("gap_mm", 0.9) * 1e-3
            # A failed run is drawn whole (how it failed); a finished one over its analysis window.
            t_from = 0.0 if row["status"] != "ok" else window_start(row) or 0.0
            finite = traj[np.isfinite(traj["r_m"]) & (traj["r_m"] < 20 * gap)]
            plots.orbit(finite, gap, ax=axes[i, j], t_from=t_from,
                        title=f"{model}: mu={case.params['mu']}\n{_direction_cell(row).replace('**', '')}"[:70])
    fig.suptitle(title)
    save_figure(fig, path, dpi=120)


def _measured_marks(case: Case) -> dict:
    """The rig's measured whirl frequency that the report compares the case with, signed as the
    spectrum's axis is (backward negative), for the spectrum to mark beside the spin's +-1X."""
    if not case.paper_freq_hz:
        return {}
    sign = -1.0 if case.paper_direction == "backward" else 1.0
    return {f"rig {case.paper_freq_hz:g} Hz": sign * case.paper_freq_hz}


def _figure_rig(res: dict, path: Path) -> None:
    """The rig's dry point and its greased point started touching the ring: full spectra with the rig's
    measured whirl marked."""
    cases = []
    for key, title, direction, hz in (("dry", "rig: 12 Hz, dry (mu 0.3)", "backward", MEASURED_WHIP_HZ),
                                      ("touching", "rig: 7 Hz, greased, started touching", "forward",
                                       GREASED_WHIRL_HZ)):
        case = Case(f"rig_{key}", "rig", title, {}, 0.0, direction, hz)
        case.results["consistent"] = res[key]
        cases.append(case)
    _figure_spectra(cases, path)


def _figure_spectra(cases: list[Case], path: Path) -> None:
    import matplotlib.pyplot as plt

    from . import plots
    from .figures import save_figure

    fig, axes = plt.subplots(1, len(cases), figsize=(4.5 * len(cases), 3.6), layout="constrained", squeeze=False)
    for j, case in enumerate(cases):
        row, traj = case.results["consistent"]
        plots.full_spectrum(traj, ax=axes[0, j], t_from=window_start(row) or 0.0, marks=_measured_marks(case))
        axes[0, j].set_title(f"{case.key} (consistent): {row['regime']}", fontsize=9)
    save_figure(fig, path, dpi=120)


def write_report(out: Path, reduced: bool = False) -> Path:
    """Run everything and write ``report.md`` and its figures into ``out``."""
    from .figures import runup_curves_data, runup_figure, save_figure
    from .io.folder import write_outputs

    lines = ["# The paper, reproduced", "",
             "Generated by `make paper` (`rubmap paper`). Peak speeds are compared in Hz, then as ratios "
             "to the model's own critical speed omega_c = sqrt(k_b/m1)/2pi = 2.25 Hz and to the paper's 2.29 Hz. "
             "Every number and verdict below is computed from the simulations of this run.", ""]

    # Fig. 5: run-ups without the ring (no contact, so both contact models coincide).
    scales = (0.01, 0.1, 1.0)
    _, peaks, omega_c = runup_curves_data(scales)
    fig = runup_figure(scales, title="Fig. 5: run-up without the ring")
    save_figure(fig, out / "fig5_runup")
    rows = []
    for _, p in peaks.iterrows():
        paper_hz = PAPER_PEAKS[p["torque_scale"]] * PAPER_OMEGA_C_HZ
        hz = p["peak_speed_hz"]
        verdict = number_verdict(hz, paper_hz)
        rows.append((f"Fig. 5, {p['torque_scale']:.0%} torque: first-passage peak",
                     f"{paper_hz:.2f} Hz ({PAPER_PEAKS[p['torque_scale']]:.2f} x 2.29 Hz)",
                     f"{hz:.2f} Hz: {hz / omega_c:.2f} x the model's omega_c, {hz / PAPER_OMEGA_C_HZ:.2f} x 2.29 Hz",
                     "the same (no contact)",
                     f"{'yes' if verdict == 'reproduced' else '**no**'} ({(hz - paper_hz) / paper_hz:+.1%} in Hz)"
                     + (" - J_m calibrated on it" if p["torque_scale"] == 1.0 else "")))

    cases = run_cases(paper_cases(reduced))
    for case in cases:
        c_row, c_traj = case.results["consistent"]
        p_row, _ = case.results["paper"]
        said = case.paper_direction + (f", FFT {case.paper_freq_hz:g} Hz" if case.paper_freq_hz else "")
        c_cell, p_cell = _direction_cell(c_row), _direction_cell(p_row)
        if case.paper_freq_hz:
            fp, ap, fn, an = spectrum_lines(c_traj, window_start(c_row) or 0.0)
            c_cell += f"; spectrum +{fp:.1f} Hz ({ap * 1e3:.2f} mm), {fn:.1f} Hz ({an * 1e3:.2f} mm)"
        agrees = agreement_cell(direction_verdict(c_row, case.paper_direction))
        if case.paper_freq_hz:  # the experiment: contact and the measured frequency matter too
            if c_row["contact_regime"] == "no_contact":
                agrees = "**no**: never touches the ring"
            else:
                line = abs(fn) if case.paper_direction == "backward" else fp
                close = abs(line - case.paper_freq_hz) <= 0.2 * case.paper_freq_hz
                agrees = (f"direction {agrees}, frequency "
                          f"{'yes' if close else '**no**'} ({line:.1f} vs {case.paper_freq_hz:g} Hz)")
        rows.append((f"{case.figure}: {case.title}", said, c_cell, p_cell, agrees))

    lines += ["| case | paper says | consistent gives | paper-model gives | agrees? |", "|---|---|---|---|---|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    lines += ["", "'agrees?' judges the `consistent` model, which must reproduce the paper's whirl directions; "
              "each run is judged, and its spectrum read, on its analysis window: the last half of a constant-speed run; a "
              "run-up's opens where it passes half its target speed, or at half its time cap if that comes first.", ""]
    lines += _damping_table(cases)

    by_key = {c.key: c for c in cases}
    fig6 = [by_key["fig6_mu0.01"], by_key["fig6_mu0.2"]]
    fig7 = [by_key[k] for k in ("fig7_mu0.01", "fig7_mu0.2", "fig7_mu0.3")]
    _figure_orbits(fig6, out / "fig6_orbits.png", "Fig. 6: run-up with the ring (last half of the run)")
    _figure_orbits(fig7, out / "fig7_orbits.png", "Fig. 7: constant speed 2.29 Hz (last half of the run)")
    exp = [by_key[k] for k in ("exp_7hz", "exp_7hz_contact", "exp_12hz")]
    _figure_spectra(exp, out / "experiment_spectra.png")
    lines += ["![Fig. 5](fig5_runup.png)", "", "![Fig. 6](fig6_orbits.png)", "", "![Fig. 7](fig7_orbits.png)", "",
              "![experiment](experiment_spectra.png)", ""]

    lines += ["## Where the models and the paper differ, and why", ""]
    lines += _explain_runups(peaks, reduced)
    lines += _explain_paper_model(cases)
    lines += _explain_forward_claims(by_key, reduced)
    lines += _explain_experiment(by_key)
    whip = dry_whip_study(out, reduced)
    figure_dry_whip(whip, out / "dry_whip_map.png")
    lines += explain_dry_whip(whip) + ["![dry whip](dry_whip_map.png)", ""]
    rig_runs = rig_experiment(reduced)
    lines += explain_rig(rig_runs)
    _figure_rig(rig_runs, out / "rig_spectra.png")
    lines += ["![the rig's spectra](rig_spectra.png)", ""]
    lines += explain_maps(rig_maps(out, reduced))
    return write_outputs(out, {"report.md": ("\n".join(lines) + "\n").encode()})[0]


def j_m_fits(scales=tuple(PAPER_PEAKS), grid=None) -> pd.DataFrame:
    """For each torque scale, the J_m on ``grid`` (kg m^2) whose run-up peak (Hz) comes
    closest to the paper's, and how close: what one J_m can and cannot do."""
    grid = np.geomspace(1e-5, 2e-3, 25) if grid is None else grid
    rows = []
    for scale in scales:
        target = PAPER_PEAKS[scale] * PAPER_OMEGA_C_HZ
        hz = np.array([runup_peak_ratio(scale, j) for j in grid]) * OMEGA_C_MODEL_HZ
        best = int(np.argmin(np.abs(hz - target)))
        side = np.sign(hz - target)
        crossings = [float(np.sqrt(grid[i] * grid[i + 1])) for i in range(len(grid) - 1) if side[i] * side[i + 1] < 0]
        above = grid >= J_M_CALIBRATED
        rows.append({"torque_scale": scale, "paper_hz": target, "best_j_m": grid[best], "best_hz": hz[best],
                     "min_hz": hz.min(), "max_hz": hz.max(), "crossings": crossings,
                     "falls_above_default": bool(np.all(np.diff(hz[above]) < 0)) if above.sum() > 1 else False})
    return pd.DataFrame(rows)


def damping_readings(scales=tuple(PAPER_PEAKS)) -> pd.DataFrame:
    """Run-up peaks (Hz) under both readings of the table's damping '0.01': a coefficient
    (N s/m, the default) and a ratio (zeta_b = zeta_t = 0.01)."""
    rows = []
    for scale in scales:
        coefficient = runup_peak_ratio(scale, J_M_CALIBRATED) * OMEGA_C_MODEL_HZ
        ratio = runup_peak_ratio(scale, J_M_CALIBRATED, zeta_b=0.01, zeta_t=0.01) * OMEGA_C_MODEL_HZ
        rows.append({"torque_scale": scale, "coefficient_hz": coefficient, "ratio_hz": ratio})
    return pd.DataFrame(rows)


def _damping_table(cases: list[Case]) -> list[str]:
    """Every whirl-direction verdict under both readings of the table's damping '0.01'."""
    lines = ["The table's damping '0.01' has no unit. Every direction verdict under both readings (`consistent` "
             "model): as a coefficient in N s/m (the default, zeta about 2e-4) and as a ratio zeta_b = zeta_t = 0.01:",
             "", "| case | paper says | coefficient | reproduced? | ratio | reproduced? |", "|---|---|---|---|---|---|"]
    for case in cases:
        coefficient, _ = case.results["consistent"]
        ratio = simulate(contact_model="consistent", t_end_s=case.t_end_s, zeta_b=0.01, zeta_t=0.01, **case.params)
        cells = []
        for row in (coefficient, ratio):
            cells += [_direction_cell(row), direction_verdict(row, case.paper_direction)]
        lines.append(f"| {case.figure}: {case.title} | {case.paper_direction} | " + " | ".join(cells) + " |")
    return lines + [""]


def _explain_runups(peaks: pd.DataFrame, reduced: bool = False) -> list[str]:
    fits = j_m_fits(grid=np.geomspace(1e-5, 2e-3, 5 if reduced else 61))
    damping = damping_readings()
    lines = ["**Fig. 5, the run-up peaks.** The paper gives its peaks as ratios to its omega_c = 2.29 Hz, the "
             f"model's own is {OMEGA_C_MODEL_HZ:.3f} Hz, so the table compares the peaks in Hz first. J_m is not "
             f"in the paper; the default (J_m = {J_M_CALIBRATED:g} kg m^2) puts the 100 % peak at 3.10 x the "
             "model's omega_c. For each torque scale separately, the J_m that brings the peak closest to the "
             "paper's, over J_m = 1e-5 ... 2e-3 kg m^2:", "",
             "| torque | paper (Hz) | best J_m (kg m^2) | its peak (Hz) | peak over the J_m range (Hz) | verdict |",
             "|---|---|---|---|---|---|"]
    for _, f in fits.iterrows():
        lines.append(f"| {f['torque_scale']:.0%} | {f['paper_hz']:.2f} | {f['best_j_m']:.2g} | {f['best_hz']:.2f} | "
                     f"{f['min_hz']:.2f}-{f['max_hz']:.2f} | {number_verdict(f['best_hz'], f['paper_hz'])} |")
    common = [f for _, f in fits.iterrows()]
    lo = max(f["best_j_m"] for f in common)
    hi = min(f["best_j_m"] for f in common)
    lines += ["", ("One J_m can serve every scale: their best values coincide." if np.isclose(lo, hi) else
                   f"The best J_m differ between scales ({min(f['best_j_m'] for f in common):.2g} to {lo:.2g} "
                   "kg m^2), so one J_m fits them only as far as each peak's range above allows."), ""]
    full = fits.set_index("torque_scale").loc[1.0]
    met = full["crossings"]
    where = ", ".join(f"{j:.2g}" for j in met) or "nowhere on the scan"
    basis = (f"Calibrating on the paper's 100 % peak in Hz ({full['paper_hz']:.2f} Hz) instead: the scan meets it "
             f"{len(met)} time(s), at J_m = {where} kg m^2. ")
    if len(met) > 1:
        grid = np.geomspace(1e-5, 2e-3, 5 if reduced else 61)
        spread = []
        for scale in (0.01, 0.1):
            hz = [runup_peak_ratio(scale, j) * OMEGA_C_MODEL_HZ for j in met]
            spread.append(f"{scale:.0%} {min(hz):.2f}-{max(hz):.2f} Hz")
        basis += ("The Hz target does not pin J_m: the 100 % peak is not monotonic in J_m there (scan of "
                  f"{len(grid)} values). At those J_m the other peaks lie at {', '.join(spread)}. The default keeps "
                  "the calibration on the ratio 3.10 x the model's omega_c")
        basis += (", where the 100 % peak falls steadily as J_m grows (on this scan)." if full["falls_above_default"]
                  else ".")
    elif len(met) == 1:
        basis += "That J_m would fit the 100 % peak in Hz; the default is calibrated on the ratio instead."
    lines += [basis, ""]
    lines += ["The damping reading (the table's '0.01' as N s/m, or as a ratio zeta = 0.01) moves the peaks to:", "",
              "| torque | coefficient (Hz) | ratio (Hz) | change |", "|---|---|---|---|"]
    for _, d in damping.iterrows():
        lines.append(f"| {d['torque_scale']:.0%} | {d['coefficient_hz']:.2f} | {d['ratio_hz']:.2f} | "
                     f"{(d['ratio_hz'] - d['coefficient_hz']) / d['coefficient_hz']:+.1%} |")
    lines.append("")
    return lines


def friction_work(traj: pd.DataFrame, until_s: float = math.inf) -> float:
    """Energy (J) friction took out of the rotor up to ``until_s`` (negative: put in), from a recording."""
    part = traj[(traj["t_s"] <= until_s) & np.isfinite(traj["friction_power_w"])]
    t, power = part["t_s"].to_numpy(), part["friction_power_w"].to_numpy()
    return float(np.sum(0.5 * (power[1:] + power[:-1]) * np.diff(t))) if len(t) > 1 else 0.0


def _explain_paper_model(cases: list[Case]) -> list[str]:
    """For every case the printed law did not finish: when the two laws' orbits part, what the
    slip did then, and how the friction work splits before and after, all from the recordings."""
    out = []
    for case in cases:
        row, traj = case.results["paper"]
        if row["status"] == "ok":
            continue
        c_row, c_traj = case.results["consistent"]
        t_part = parting(c_traj, traj)
        ev = runaway_evidence(traj)
        before = friction_work(traj, t_part)
        total = friction_work(traj)
        after = total - before
        reversal = ev.get("t_reversal_s", math.nan)
        if math.isfinite(reversal):
            slip = (f"the contact point's slip first runs backward at t = {reversal:.2f} s"
                    + (", which is when they part" if abs(reversal - t_part) <= 0.05 else
                       f", {abs(reversal - t_part):.2f} s {'before' if reversal < t_part else 'after'} they part"))
        else:
            slip = "the contact point's slip never runs backward before the printed run ends"
        after_text = (f"puts {-after:.0f} J into the rotor" if after < 0 else f"takes {after:.0f} J out of the rotor")
        if math.isfinite(reversal):
            late = total - friction_work(traj, reversal)
            after_text += (f" ({abs(late):.0f} J of it after the slip reversal)" if math.copysign(1, late) ==
                           math.copysign(1, after) else "")
        out.append(
            f"**{case.figure}, {case.title}: the printed law ends `{row['status']}` at t = {row['t_final_s']:.2f} s.** "
            f"The printed and the consistent law give the same orbit (within 1 um) until t = {t_part:.2f} s; "
            f"{slip}. Up to then the printed law's friction had {'taken' if before >= 0 else 'put'} "
            f"{abs(before):.3f} J {'out of' if before >= 0 else 'into'} the rotor; from then on "
            f"its friction, which keeps pointing against the spin whatever the contact point does, {after_text} "
            f"before the run ends. The consistent law, whose friction opposes the slip, takes "
            f"{c_row['friction_energy_j']:.2f} J out over its whole run and ends "
            f"{c_row['regime'].replace('_', ' ')}."
        )
        out.append("")
    return out


def onset_distribution(params: dict, replicas: int, t_end_s: float, perturb_m: float = 1e-9) -> np.ndarray:
    """Backward-whirl onset times (s; NaN: not by ``t_end_s``) of ``replicas`` starts of one case,
    replica 0 as given and the others moved by at most ``perturb_m`` (as ``[ensemble]`` does)."""
    from .cases import param_vector, resolve_params
    from .sweep.grid import perturbation

    p = param_vector(resolve_params(params))
    onsets = []
    for k in range(replicas):
        dx, dy = perturbation(p, k, perturb_m) if k else (0.0, 0.0)
        onsets.append(simulate(t_end_s=t_end_s, x0_m=dx, y0_m=dy, **params)["backward_onset_s"])
    return np.array(onsets)


def _explain_forward_claims(by_key: dict, reduced: bool) -> list[str]:
    """The paper's forward whirl at mu 0.01 (Figs. 6 and 7) against the onset of backward whirl
    over perturbed starts and longer runs."""
    replicas, long_s = (4, 8.0) if reduced else (16, 30.0)
    lines = []
    for key in ("fig6_mu0.01", "fig7_mu0.01"):
        case = by_key[key]
        onsets = onset_distribution(case.params, replicas, long_s)
        by_paper = int(np.sum(onsets <= case.t_end_s))
        by_long = int(np.sum(np.isfinite(onsets)))
        times = ", ".join(f"{t:.1f}" for t in np.sort(onsets[np.isfinite(onsets)])) or "none"
        verdict = "reproduced" if by_paper <= replicas // 2 else "not reproduced"
        switched = onsets[np.isfinite(onsets)]
        spread = float(np.ptp(switched)) if len(switched) else math.nan
        one_draw = is_one_draw(switched)
        lines += [f"**{case.figure}, {case.title}: forward whirl over {replicas} starts.** Started {replicas} times, "
                  f"moved by at most 1 nm, the whirl had turned backward to stay by {case.t_end_s:g} s (the paper's "
                  f"run) in {by_paper} of {replicas} starts and by {long_s:g} s in {by_long} (onset times: {times} s). "
                  + (f"The {len(switched)} that switched did so within {spread:.3f} s of one another, no more than the "
                     f"onset rule resolves ({ONSET_RESOLUTION_S:g} s): the starts did not spread the outcome, so this "
                     f"is one draw, not a majority of {replicas}, and the paper's forward whirl at {case.t_end_s:g} s "
                     f"is {verdict} as that one outcome."
                     if one_draw else
                     f"The paper's forward whirl at {case.t_end_s:g} s is therefore {verdict} as the majority outcome"
                     + (f" (the onsets spread over {spread:.3f} s)." if len(switched) > 1 else "."))
                  + f" Over {long_s:g} s the forward state "
                  f"{'persists in most starts' if by_long <= replicas // 2 else 'does not last in most'}.", ""]
    return lines


def _explain_experiment(by_key: dict) -> list[str]:
    seven, touching, twelve = by_key["exp_7hz"], by_key["exp_7hz_contact"], by_key["exp_12hz"]
    r7, _ = seven.results["consistent"]
    rt, tt = touching.results["consistent"]
    r12, t12 = twelve.results["consistent"]
    forced = r7["pred_free_amp_m"]  # the free unbalance orbit at 7 Hz (closed form)
    fp, ap, fn, an = spectrum_lines(tt, window_start(rt) or 0.0)
    f12 = spectrum_lines(t12, window_start(r12) or 0.0)
    radius = 0.05 / abs(r12["whirl_ratio"]) if r12["whirl_ratio"] else math.nan
    touches = r7["contact_fraction"] > 0
    lines_7 = [line for line in (fp, abs(fn)) if math.isfinite(line)]
    shows = any(abs(line - 12.5) <= 0.2 * 12.5 for line in lines_7)
    backward = r12["whirl_direction"] == "backward"
    return [
        "**The experiment at 7 Hz (greased).** Started from rest at constant speed, the 9.3 g unbalance "
        f"{'touches' if touches else 'never reaches'} the ring: the forced response is {forced * 1e3:.2f} mm against "
        f"a 0.9 mm gap, and the largest R is {r7['amp_max_m'] * 1e3:.2f} mm ({r7['regime'].replace('_', ' ')}). The "
        "rig ran up to speed with its motor and touched the ring on the way, so the model was also started touching "
        f"the ring in forward whirl: it then ends {rt['regime'].replace('_', ' ')} (whirl ratio "
        f"{rt['whirl_ratio']:+.2f}) with full-spectrum lines at +{fp:.1f} Hz ({ap * 1e3:.2f} mm) and {fn:.1f} Hz "
        f"({an * 1e3:.2f} mm): {'one of them is' if shows else 'neither is'} within 20 % of the measured 12.5 Hz "
        f"line (the model's free whirl is at +-{OMEGA_C_MODEL_HZ:.2f} Hz, its forcing at 7 Hz).",
        "",
        f"**The experiment at 12 Hz (dry).** The consistent model whirls {r12['whirl_direction']}"
        f"{', as measured' if backward else ', where the rig whirled backward'}, "
        f"{'rolling' if r12['regime'] == 'backward_rolling' else r12['regime'].replace('_', ' ')} "
        f"(slip ratio {r12['slip_ratio']:.4f}) at {r12['whirl_freq_hz']:.0f} Hz (spectrum line {f12[2]:.1f} Hz), "
        "where the rig slipped at 23 Hz. A rolling frequency is set by the contact radius: "
        f"|psi'/Omega| = {abs(r12['whirl_ratio']):.2f} = R_d/R gives R = {radius * 1e3:.1f} mm: the penalty contact "
        f"lets the disk sink {r12['pen_ratio']:.1f} gaps into the ring. The paper's rolling estimate of 667 Hz "
        "(389 Hz at 7 Hz) uses the gap itself as that radius. "
        + ("This case lies outside the penalty contact's validity (invalid_reason = "
           f"{r12['invalid_reason']}), so its frequency should not be trusted." if not r12["valid"] else
           "The case is within the penalty contact's validity."),
        "",
    ]


#: The rig as built (``engine.rig``) at the dry measurement's point, under the flagship map's solver.
RIG_SOLVER = dict(integrator="auto", rtol=1e-8, atol_pos=1e-13, atol_vel=1e-10)
RIG_DRY = dict(rig="paper", mu=rig.DRY_MU, gap_m=rig.DRY_GAP_M, speed_hz=rig.DRY_SPEED_HZ)
#: The greased measurement (``engine.rig``), at frictions the paper does not give (grease: a few hundredths).
GREASED_WHIRL_HZ, GREASED_SPEED_HZ, GREASED_MU = rig.GREASED_WHIRL_HZ, rig.GREASED_SPEED_HZ, (0.01, 0.03, 0.05)
#: The paper's section 3 gives the rig's shaft as 8 x 1000 mm; Table 1's k_b is 620 mm's.
SECTION_3_SHAFT_M = 1.0


def _touching_start(speed_hz: float) -> dict:
    """A start touching the ring (0.95 mm out, the gap 0.9 mm) in synchronous forward whirl at ``speed_hz``."""
    return dict(x0_mm=0.95, vy0_m_s=0.95e-3 * 2 * math.pi * speed_hz)


def forward_mode_support(target_hz: float = GREASED_WHIRL_HZ) -> float:
    """The support stiffness (N/m) at which rotor and ring in contact, moving together, have their natural
    frequency sqrt((k_b + k_s) / (m1 + m_s)) at ``target_hz``: what a forward whirl at that frequency needs."""
    ring = rig.parameters()
    m1 = DEFAULTS["m_d"] + ring["m_e"]
    return (2 * math.pi * target_hz) ** 2 * (m1 + ring["m_s"]) - DEFAULTS["k_b"]


def unbalance_to_reach(gap_m: float, speed_hz: float) -> float:
    """The unbalance mass (kg, at the paper's 28.2 mm x 28.2 mm) whose free orbit at ``speed_hz`` reaches
    ``gap_m``: m_e e W^2 = gap ((m_d + m_e) W^2 - k_b) above the critical speed, solved for m_e."""
    omega2 = (2 * math.pi * speed_hz) ** 2
    e = math.hypot(DEFAULTS["ex_m"], DEFAULTS["ey_m"])
    return gap_m * (DEFAULTS["m_d"] * omega2 - DEFAULTS["k_b"]) / (omega2 * (e - gap_m))


def section_3_shaft_mode() -> tuple[float, float, float]:
    """The coupled mode (Hz) of the shaft and disk had the shaft been section 3's 8 x 1000 mm of steel:
    (at rest, backward at 12 Hz, k_b (N/m)); Table 1's k_b = 3 E I / L^3 at 620 mm gives E."""
    from .cases import param_vector, resolve_params
    from .metrics.limits import coupled_mode_hz

    length = SECTION_3_SHAFT_M
    ei = DEFAULTS["k_b"] * DEFAULTS["shaft_length_m"] ** 3 / 3.0
    k_b = 3.0 * ei / length**3
    mass = DEFAULTS["shaft_mass_kg"] * length / DEFAULTS["shaft_length_m"]
    p = param_vector(resolve_params({"k_b": k_b, "shaft_length_m": length, "shaft_mass_kg": mass,
                                     "m_e": EXPERIMENT_M_E}))[None, :]
    return float(coupled_mode_hz(p, 0.0, True)[0]), float(coupled_mode_hz(p, 12.0, True)[0]), k_b


def rig_experiment(reduced: bool = False) -> dict:
    """The experiment on the rig as built: the dry point (constant speed, and the controlled drive), the
    greased point (from rest at a few frictions, and started touching the ring in forward whirl), and both on
    the support a 12.5 Hz forward whirl would need; each a (row, trajectory) or a row."""
    t_end = 2.0 if reduced else 4.0
    k_fwd = forward_mode_support()
    greased = dict(rig="paper", gap_mm=0.9, speed_hz=GREASED_SPEED_HZ, t_end_s=t_end, **RIG_SOLVER)
    return {
        "dry": simulate(**RIG_DRY, t_end_s=t_end, record=RECORD_DT, **RIG_SOLVER),
        "controlled": simulate(**RIG_DRY, drive="controlled", t_end_s=t_end, record=1e-3, **RIG_SOLVER),
        "greased": {mu: simulate(mu=mu, **greased) for mu in GREASED_MU},
        "touching": simulate(mu=GREASED_MU[0], record=RECORD_DT, **_touching_start(GREASED_SPEED_HZ), **greased),
        "k_forward": k_fwd,
        "touching_forward": simulate(mu=GREASED_MU[0], k_s=k_fwd, record=RECORD_DT,
                                     **_touching_start(GREASED_SPEED_HZ), **greased),
        "dry_forward": simulate(**RIG_DRY, k_s=k_fwd, t_end_s=t_end, **RIG_SOLVER),
    }


def _time_below(traj: pd.DataFrame, level_hz: float) -> float:
    """The first time (s) the motor's speed is below ``level_hz`` (NaN if never)."""
    below = traj["omega_rad_s"].to_numpy() < 2 * math.pi * level_hz
    return float(traj["t_s"].to_numpy()[np.argmax(below)]) if below.any() else math.nan


def explain_rig(res: dict) -> list[str]:
    """The report's section on the rig as built, every number and verdict from ``rig_experiment``."""
    return _rig_dry(res) + _rig_drive(res) + _rig_greased(res) + _rig_section_3()


def _rig_dry(res: dict) -> list[str]:
    """The rig as built, and its dry point."""
    ring = rig.parameters()
    dry, dry_traj = res["dry"]
    line = spectrum_lines(dry_traj, window_start(dry) or 0.0)[2]
    whips = reproduces_dry_whip(dry)
    lines = ["## The rig as built", "",
             f"`engine.rig` puts the paper's rotor on its test rig: the experiment's {ring['m_e'] * 1e3:g} g unbalance, "
             f"the ring of {ring['m_s']:.2f} kg (Table 1's mass: {rig.RING_WIDTH_M * 1e3:.1f} mm wide) on a support of "
             f"k_s = {ring['k_s']:.3g} N/m and c_s = {ring['c_s']:.3g} N s/m (`python -m engine.calibration support` "
             f"fits it to the dry measurement), and the contact K_c = {ring['K_c']:.3g} N/m (the steel line contact in "
             "series with the ring's wall). This is the flagship map's rig (`sweeps/friction.toml`).", "",
             f"**The dry point on the rig** (12 Hz, gap 0.9 mm, mu 0.3, from rest): "
             f"{dry['regime'].replace('_', ' ')} at {dry['whirl_freq_hz']:.2f} Hz (full-spectrum line {line:.1f} Hz), "
             f"slip ratio {dry['slip_ratio']:.3f}, {'valid' if dry['valid'] else 'not valid'}, "
             f"{'inside' if dry['in_model_range'] else 'beyond'} the model's range (model_max_hz "
             f"{dry['model_max_hz']:.1f} Hz): the rig's backward whirl at {MEASURED_WHIP_HZ:g} +- {WHIP_BAND_HZ:g} Hz "
             f"with slip is {'reproduced' if whips else 'not reproduced'}.", ""]
    return lines


def _rig_drive(res: dict) -> list[str]:
    """Whether the paper's motor could have held the dry point's speed against its whip."""
    from ._jit import python_of
    from .model.motor import motor_torque

    curve = python_of(motor_torque)
    dry = res["dry"][0]
    friction_torque = 0.3 * dry["win_fn_mean_n"] * DEFAULTS["R_d_m"]
    at_speed, stall = curve(2 * math.pi * 12.0, 1.0), curve(0.0, 1.0)
    holds = dry["torque_max_nm"] <= at_speed
    ctl, ctl_traj = res["controlled"]
    fell = _time_below(ctl_traj, 0.5 * 12.0)
    return [f"**Could the paper's motor have held 12 Hz against that whip?** Its friction torque mu F_n R_d = 0.3 x "
            f"{dry['win_fn_mean_n']:.1f} N x 0.05 m = {friction_torque:.2f} N m is what the ideal constant-speed "
            f"drive supplies (its mean torque {dry['torque_mean_nm']:.2f} N m, largest {dry['torque_max_nm']:.2f} N m). "
            f"The paper's motor curve gives {at_speed:.3f} N m at 12 Hz and {stall:.3f} N m at stall: "
            + ("yes, it could." if holds else
               f"no, the whip takes {dry['drive_torque_ratio']:.2f} times what the curve gives at 12 Hz "
               f"(drive_torque_ratio), {dry['torque_max_nm'] / stall:.2f} times its stall torque.")
            + f" Under the controlled drive, which holds 12 Hz while the curve allows it and gives the curve's torque "
            f"beyond, the speed {'falls below 6 Hz at %.2f s' % fell if math.isfinite(fell) else 'stays above 6 Hz'} "
            f"and ends at {ctl['speed_final_hz']:.2f} Hz, the rotor {ctl['regime'].replace('_', ' ')} at "
            f"{ctl['whirl_freq_hz']:.1f} Hz"
            + (". The rig ran at 12 Hz through its whip, so its inverter-fed drive gave more than the printed curve, "
               "or its whip pressed less: a whip the curve could hold at 12 Hz presses mu F_n <= "
               f"{at_speed / DEFAULTS['R_d_m']:.1f} N. The flagship therefore keeps the paper's ideal constant-speed "
               "drive and says, cell by cell, how much of the paper's motor each speed took." if not holds else "."),
            ""]


def _rig_greased(res: dict) -> list[str]:
    """The greased point on the rig, and on the support that would give it its forward mode."""
    ring = rig.parameters()
    g = res["greased"]
    free_amp = g[GREASED_MU[0]]["pred_free_amp_m"]  # the free unbalance orbit at 7 Hz (closed form)
    ends = ", ".join(f"mu {mu:g}: {row['regime'].replace('_', ' ')} (largest R {row['amp_max_m'] * 1e3:.2f} mm)"
                     for mu, row in g.items())
    touch, touch_traj = res["touching"]
    tp, _, tn, _ = spectrum_lines(touch_traj, window_start(touch) or 0.0)
    fwd, fwd_traj = res["touching_forward"]
    fp, _, fn, _ = spectrum_lines(fwd_traj, window_start(fwd) or 0.0)
    dry_fwd = res["dry_forward"]
    k_fwd = res["k_forward"]

    def shows(row, f_plus):
        return (row["whirl_direction"] == "forward" and row["contact_regime"] != "no_contact"
                and abs(f_plus - GREASED_WHIRL_HZ) <= 0.2 * GREASED_WHIRL_HZ)

    greased_here = shows(touch, tp) or any(shows(row, math.nan) for row in g.values())
    dry_whips_there = dry_fwd["regime"] == "backward_slipping" and rig.near_the_dry_whip(dry_fwd["whirl_freq_hz"])
    both = shows(fwd, fp) and dry_whips_there
    reach = unbalance_to_reach(0.9e-3, GREASED_SPEED_HZ)
    return [f"**The greased point on the rig** (7 Hz, gap 0.9 mm, mu {GREASED_MU[0]:g}-{GREASED_MU[-1]:g}, from rest): "
            f"{ends}. The free orbit of the 9.3 g unbalance at 7 Hz is {free_amp * 1e3:.2f} mm, inside the 0.9 mm gap; "
            f"reaching the gap at 7 Hz takes an unbalance of {reach * 1e3:.0f} g. Started touching the ring in forward "
            f"whirl, the rig ends {touch['regime'].replace('_', ' ')} (whirl ratio {touch['whirl_ratio']:+.2f}), its "
            f"full spectrum's lines at +{tp:.1f} and {tn:.1f} Hz. The rig's greased whirl, forward at "
            f"{GREASED_WHIRL_HZ:g} Hz with the motor at 7 Hz, is "
            f"{'reproduced' if greased_here else 'not reproduced'} on the rig as fitted to the dry one.", "",
            f"A forward whirl at {GREASED_WHIRL_HZ:g} Hz, faster than the spin, needs a forward mode there: rotor and "
            f"ring in contact, moving together, have theirs at sqrt((k_b + k_s) / (m1 + m_s)), {GREASED_WHIRL_HZ:g} Hz "
            f"on a support of k_s = {k_fwd:.3g} N/m, {ring['k_s'] / k_fwd:.1f} times softer than the dry whip's. On "
            f"that support, started touching in forward whirl, the greased point ends "
            f"{fwd['regime'].replace('_', ' ')} (whirl ratio {fwd['whirl_ratio']:+.2f}, lines +{fp:.1f} and "
            f"{fn:.1f} Hz): {'the' if shows(fwd, fp) else 'no'} forward whirl at {GREASED_WHIRL_HZ:g} Hz"
            f"{'' if shows(fwd, fp) else ' either'}; and the dry point ends {dry_fwd['regime'].replace('_', ' ')} at "
            f"{dry_fwd['whirl_freq_hz']:.1f} Hz: {'still' if dry_whips_there else 'no longer'} the dry whip. "
            + ("Both measurements hold on that one support." if both else
               "The two measurements do not hold on one support of this model"
               + ("" if greased_here or shows(fwd, fp) else
                  f", and the greased one on neither support: its forward rub whirls with the spin, not at "
                  f"{GREASED_WHIRL_HZ:g} Hz")
               + ". Whether the rig's unbalance, gap or support differed between the two tests, this pair of "
               "measurements cannot say."), ""]


def _rig_section_3() -> list[str]:
    """Where section 3's 1000 mm shaft would have its coupled mode."""
    rest, backward_12, k_b = section_3_shaft_mode()
    return [f"**The shaft of section 3.** The paper's section 3 gives the rig's shaft as 8 x 1000 mm; Table 1's k_b "
            "is the 620 mm shaft's (docs/closed_forms.md, section 5). Had the shaft been 1000 mm long (k_b = "
            f"{k_b:.0f} N/m), its coupled bending and tilt mode would lie at {rest:.1f} Hz at rest and "
            f"{backward_12:.1f} Hz backward at 12 Hz"
            + (f": the measured {MEASURED_WHIP_HZ:g} Hz would then be near a mode the planar model does not have, a "
               "coincidence the model can neither confirm nor rule out."
               if rig.near_the_dry_whip(rest) or rig.near_the_dry_whip(backward_12)
               else "."), ""]


#: The maps ``make paper`` reports on: the flagship (the rig as built) and the two of the same grids.
MAPS = ("friction", "rigid_ring", "paper_friction")
#: What ``make paper --reduced`` keeps of the maps' axes.
REDUCED_MAP_AXES = {"mu": [0.0, 0.3], "gap_mm": [0.9], "speed_hz": [2.29, 12.0], "torque_scale": [1.0]}


def map_config(name: str, reduced: bool = False):
    """``sweeps/<name>.toml``, or with ``reduced`` the same config with each axis cut to ``REDUCED_MAP_AXES``."""
    return _reduced_config(f"{name}.toml", REDUCED_MAP_AXES if reduced else None)


def _reduced_config(file_name: str, axes: dict | None):
    """A shipped config, or a copy of it (text and all, named ``<name>_reduced``, so its folder describes
    itself) with each axis named in ``axes`` cut to those values."""
    from .io.config import load_config, parse_config, resolve_config_path

    config = load_config(resolve_config_path(file_name))
    if axes is None:
        return config
    text = config.text.replace(f'name = "{config.name}"', f'name = "{config.name}_reduced"')
    for key, values in axes.items():
        # An axis is a list or a range table; a fixed value of the same name stays.
        text = re.sub(rf"^{key} = (\[.*\]|\{{.*\}})$", f"{key} = {values!r}", text, flags=re.MULTILINE)
    return parse_config(text, config.path)


def rig_maps(out: Path, reduced: bool = False) -> dict[str, pd.DataFrame]:
    """Run (or resume, where this engine wrote them) the flagship and the two maps of its grids in
    ``out / "maps"``, and return them by name."""
    from .io.safedir import FolderError
    from .sweep.run import run_sweep

    maps = {}
    for name in MAPS:
        folder = out / "maps" / name
        config = map_config(name, reduced)
        try:
            run_sweep(config, out=folder, progress=not reduced)
        except FolderError:  # another engine's or config's map: the report is this engine's
            run_sweep(config, out=folder, force=True, progress=not reduced)
        maps[name] = read_map(folder)
    return maps


def explain_maps(maps: dict[str, pd.DataFrame]) -> list[str]:
    """The flagship's sentences (``engine.analysis.summary_lines``) against the two other maps, and where
    backward whirl sets in on it, from the maps."""
    from .analysis import comparison, map_summary, onset_lines, summary_lines

    flagship = maps[MAPS[0]]
    others = [(name, map_summary(maps[name]), comparison(maps[name], flagship)) for name in MAPS[1:]]
    return (["## The rig map", "",
             "The flagship map (`sweeps/friction.toml`) is the rig as built over the grids of `sweeps/rigid_ring.toml` "
             "(Table 1 on a rigid steel ring) and `sweeps/paper_friction.toml` (Table 1 as printed); `make paper` runs "
             "all three into `maps/`. Every sentence below is computed from them (`engine.analysis.summary_lines`, as "
             "docs/flagship.md):", ""]
            + [line for sentence in summary_lines(MAPS[0], map_summary(flagship), others) for line in (sentence, "")]
            + onset_lines(flagship) + [""])


#: The dry-whip study is a sweep anyone can rerun on its own (``make sweep CONFIG=dry_whip.toml``).
DRY_WHIP_CONFIG = "dry_whip.toml"
#: How close to the rig's 23 Hz a simulated whip must whirl to count as the measured one (``engine.rig``).
WHIP_BAND_HZ = rig.WHIP_BAND_HZ
#: What ``make paper --reduced`` (the tests) keeps of each of the study's axes.
REDUCED_AXES = {"c_s": [10.0, 150.0], "mu": [0.3], "k_s": [1.0e5], "m_s": [0.38], "torque_scale": [0.03]}
#: Each of the study's grids, as the start it makes.
STARTS = {"from_rest": "from rest", "from_runup": "from a motor run-up held at 12 Hz",
          "stribeck": "from rest, with Stribeck friction"}
#: The study's outcome classes: one per case, on the engine's own labels (its slip ratio tells a
#: backward roll from a backward slip), so that no case is counted twice.
WHIP_CLASSES = ("dry whip", "backward rolling", "no backward whirl", "outside the model", "failed")
#: The study's support and friction: a cell of one start and a cell of another with these alike are
#: the same machine started two ways.
SUPPORT_KEYS = ["c_s", "mu", "k_s", "m_s", "friction"]


def dry_whip_config(reduced: bool = False):
    """``sweeps/dry_whip.toml``, or with ``reduced`` the same config with each axis cut to
    ``REDUCED_AXES`` (a config of its own, text and all, so its folder describes itself)."""
    return _reduced_config(DRY_WHIP_CONFIG, REDUCED_AXES if reduced else None)


def dry_whip_study(out: Path, reduced: bool = False) -> pd.DataFrame:
    """Run (or reuse, if finished by this engine) the dry-whip sweep in ``out / "dry_whip"`` and return
    its map.  A folder of another engine's study is started over: the paper's report is this
    engine's."""
    from .sweep.run import run_sweep

    folder = out / "dry_whip"
    run_sweep(dry_whip_config(reduced), out=folder, force=True, progress=not reduced)
    return read_map(folder)


def whip_class(df: pd.DataFrame) -> pd.Series:
    """Each case's class in ``WHIP_CLASSES``: failed (_status not ok), outside the model (ok, but not
    valid or beyond the model's frequency range), else dry whip (backward_slipping), backward
    rolling, or no backward whirl."""
    cls = pd.Series("no backward whirl", index=df.index)
    cls[df["regime"] == "backward_rolling"] = "backward rolling"
    cls[df["regime"] == "backward_slipping"] = "dry whip"
    cls[~(df["valid"] & df["in_model_range"])] = "outside the model"
    cls[df["_status"] != "ok"] = "failed"
    return cls


#: The dry-whip figure's colours, one per class (and the whip split at the rig's band).
WHIP_COLOURS = {"dry whip at 23 +- 2 Hz": "#d62728", "dry whip elsewhere": "#ff9896", "backward rolling": "#1f77b4",
                "no backward whirl": "#c7c7c7", "outside the model": "#ffe9a8", "failed": "#000000"}


def figure_dry_whip(df: pd.DataFrame, path: Path) -> None:
    """The from-rest cells over support damping x friction, one panel per support stiffness, at the
    rig's ring mass: each cell's class, the whip split at the rig's 23 +- 2 Hz."""
    import matplotlib.pyplot as plt

    from . import plots
    from .figures import save_figure

    rest = df[(df["grid"] == "from_rest") & (df["m_s"] == df["m_s"].min())].copy()
    if rest.empty:
        return
    cls = whip_class(rest)
    band = rig.near_the_dry_whip(rest["whirl_freq_hz"])
    cls[cls == "dry whip"] = np.where(band[cls == "dry whip"], "dry whip at 23 +- 2 Hz", "dry whip elsewhere")
    rest["class"] = cls
    stiffnesses = np.sort(rest["k_s"].unique())
    fig, axes = plt.subplots(1, len(stiffnesses), figsize=(3.3 * len(stiffnesses) + 1.8, 3.3), layout="constrained",
                             squeeze=False)
    for ax, k_s in zip(axes.flat, stiffnesses):
        plots.category_map(rest[rest["k_s"] == k_s], "c_s", "mu", "class", WHIP_COLOURS, ax=ax, legend=False,
                           title=f"k_s = {k_s:.3g} N/m")
    plots.category_legend(axes.flat[-1], rest["class"], WHIP_COLOURS, plots.untrusted_handles(rest))
    fig.suptitle(f"12 Hz from rest on a flexible ring (m_s {rest['m_s'].min():g} kg): where the rotor whips")
    save_figure(fig, path, dpi=120)


def _span(values: pd.Series, fmt: str, unit: str = "") -> str:
    lo, hi = values.min(), values.max()
    return (f"{lo:{fmt}}" if lo == hi else f"{lo:{fmt}}-{hi:{fmt}}") + unit


def _sentence_start(start: str) -> str:
    return f"**{start[0].upper()}{start[1:]}**"


def _region_sentence(start: str, cells: pd.DataFrame) -> str:
    return (f"{_sentence_start(start)}, {len(cells)} valid "
            f"{'cell whips' if len(cells) == 1 else 'cells whip'} backward at {MEASURED_WHIP_HZ:g} +- "
            f"{WHIP_BAND_HZ:g} Hz ({_span(cells['whirl_freq_hz'].abs(), '.1f', ' Hz')}): support damping c_s "
            f"{_span(cells['c_s'], 'g', ' N s/m')}, mu {_span(cells['mu'], 'g')}, k_s "
            f"{_span(cells['k_s'], '.3g', ' N/m')}, m_s {_span(cells['m_s'], 'g', ' kg')}; slip ratio "
            f"{_span(cells['slip_ratio'], '.3f')}, penetration {_span(cells['pen_ratio'] * 100, '.2f', ' %')} of "
            f"the gap, ring orbit {_span(cells['win_ring_amp_mean_m'] * 1e3, '.2f', ' mm')}.")


def _absent_sentence(start: str, cases: pd.DataFrame, at_speed: pd.DataFrame, elsewhere: list[str]) -> str:
    """Why a start gives no whip at 23 Hz: where its cases ended, and whether the closed form holds a
    stable whip for the same machine (``at_speed``: constant-speed cells whose predictions stand
    for these cases') that the start does not reach."""
    cls = whip_class(cases)
    parts = [f"{n} {name}" for name, n in cls.value_counts().items()]
    said = f"{_sentence_start(start)}, no valid cell whips at {MEASURED_WHIP_HZ:g} +- {WHIP_BAND_HZ:g} Hz: its " \
           f"{len(cases)} cases end {', '.join(parts)}."
    if "runup_outcome" in cases and (cases["drive"] == "motor").any():
        held = cases[cases["runup_outcome"] == "held"]
        reached = cases[cases["runup_outcome"] == "reached"]
        short = int((cases["runup_outcome"] == "short").sum())
        said += (f" Rub held {len(held)} of the run-ups below 12 Hz for the whole cap"
                 + (f" (at {_span(held['speed_final_hz'], '.1f', ' Hz')})" if len(held) else "")
                 + (f", {short} were still climbing at the cap (short)" if short else "")
                 + f"; {len(reached)} reached 12 Hz, "
                 f"{int((reached['regime'] == 'no_contact').sum())} of them without touching the ring.")
    near = rig.near_the_dry_whip(at_speed["pred_whip_hz"])
    stable = near & (at_speed["pred_whip_growth_per_s"] < 0)
    if stable.any():
        machines = len(at_speed[stable].drop_duplicates(SUPPORT_KEYS))  # a machine's run-ups at each torque: once
        said += (f" The closed form holds a stable whip at {MEASURED_WHIP_HZ:g} +- {WHIP_BAND_HZ:g} Hz at 12 Hz for "
                 f"{machines} of these {len(cases.drop_duplicates(SUPPORT_KEYS))} machines (support and friction): it "
                 "exists there, and this start does not reach it"
                 + (f"; {' and '.join(elsewhere)} {'does' if len(elsewhere) == 1 else 'do'}." if elsewhere else "."))
    else:
        said += " The closed form has no stable whip near 23 Hz in these cells either."
    return said


def explain_dry_whip(df: pd.DataFrame) -> list[str]:
    """The report's section on the flexible ring at 12 Hz, every number and verdict from the study's
    map ``df`` (``dry_whip_study``)."""
    cls = whip_class(df)
    scanned = ", ".join(f"{name} {_span(df[name], '.3g')}" for name in ("c_s", "mu", "k_s", "m_s"))
    lines = ["**A flexible ring at 12 Hz (dry whip).** A fixed ring lets the 12 Hz case roll backward, at hundreds "
             "of Hz; the rig slipped at 23 Hz. A stator that moves gives the classical dry whip (Black 1968): rotor "
             "and ring whirl backward together, slipping, and friction's power into the whirl is what the viscous "
             "losses of rotor and ring support take (docs/closed_forms.md, section 6). The paper gives no data on "
             f"the ring's support, so `sweeps/dry_whip.toml` scans it: {len(df)} cases of the rig as built "
             f"(engine.rig: m_e 9.3 g, gap 0.9 mm, contact K_c {df['K_c'].iloc[0]:.3g} N/m) over {scanned} (N s/m, "
             "-, N/m, kg). A case counts as dry whip when it is valid, within the model's frequency range and "
             "`backward_slipping` (slip ratio above the rolling limit); each case has one class.", "",
             "| start | cases | " + " | ".join(WHIP_CLASSES) + " |", "|---|---|" + "---|" * len(WHIP_CLASSES)]
    grids = [g for g in STARTS if g in set(df["grid"])]
    for grid in grids:
        counts = cls[df["grid"] == grid].value_counts()
        lines.append(f"| {STARTS[grid]} | {int((df['grid'] == grid).sum())} | "
                     + " | ".join(str(int(counts.get(c, 0))) for c in WHIP_CLASSES) + " |")
    lines.append("")
    band = rig.near_the_dry_whip(df["whirl_freq_hz"])
    found = df[(cls == "dry whip") & band]
    reaching = [STARTS[g] for g in grids if (found["grid"] == g).any()]
    for grid in grids:
        cells = found[found["grid"] == grid]
        if len(cells):
            lines += [_region_sentence(STARTS[grid], cells), ""]
            continue
        cases = df[df["grid"] == grid]
        # A run-up has no one speed, so no closed form of its own: the same machine at constant speed
        # stands for it (the from-rest cell of its support), as the hold keeps 12 Hz.
        at_speed = cases
        if (cases["drive"] == "motor").all() and (df["drive"] == "constant_speed").any():
            twins = df[df["drive"] == "constant_speed"].drop_duplicates(SUPPORT_KEYS)
            at_speed = cases[SUPPORT_KEYS].merge(twins, on=SUPPORT_KEYS, how="inner")
        lines += [_absent_sentence(STARTS[grid], cases, at_speed, reaching), ""]
    whips = df[cls == "dry whip"]
    if len(whips):
        dev = whips["dev_whip_hz"].abs()
        stable = df["pred_whip_growth_per_s"] < 0
        rest = df["grid"] == "from_rest"
        lines += [f"**The closed form against the simulation.** Over the {len(whips)} dry-whip cases the predicted "
                  f"whirl frequency is off by {dev.median():.2%} in the median and {dev.max():.2%} at most, the "
                  f"ring's orbit by {whips['dev_whip_ring_orbit'].abs().median():.2%} in the median. From rest, "
                  f"{int((rest & stable & (cls == 'dry whip')).sum())} of the {int((rest & stable).sum())} cells "
                  "whose whip the linearisation calls stable end in it, and "
                  f"{int((rest & ~stable & (cls == 'dry whip')).sum())} of the {int((rest & ~stable).sum())} whose "
                  "whip it calls unstable or finds none (a weakly growing whip can outlast the window).", ""]
    verdict = ("supported: the model whips at the rig's frequency, valid, " + " and ".join(reaching)
               if reaching else "not reproduced by this study: no start reaches a valid whip near 23 Hz")
    lines += [f"Whether the rig's 23 Hz is a dry whip on a flexible ring is therefore {verdict}. The support's "
              "damping, stiffness and mass that give it are the study's, not measured ones; each cell is one start.",
              ""]
    if len(found):
        lines += ["| start | c_s (N s/m) | mu | k_s (N/m) | m_s (kg) | whirl (Hz) | predicted (Hz) | slip | "
                  "penetration (gap) | ring orbit (mm) |", "|---|---|---|---|---|---|---|---|---|---|"]
        for _, r in found.sort_values(["grid", "c_s", "mu", "k_s", "m_s"]).iterrows():
            lines.append(f"| {STARTS[r['grid']]} | {r['c_s']:g} | {r['mu']:g} | {r['k_s']:.3g} | {r['m_s']:g} | "
                         f"{r['whirl_freq_hz']:.2f} | {r['pred_whip_hz']:.2f} | {r['slip_ratio']:.3f} | "
                         f"{r['pen_ratio']:.4f} | {r['win_ring_amp_mean_m'] * 1e3:.2f} |")
        lines.append("")
    return lines


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="rubmap paper", description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results/paper", help="output folder (default results/paper)")
    parser.add_argument("--reduced", action="store_true", help="shorter runs (what the tests do)")
    args = parser.parse_args(argv)
    path = write_report(Path(args.out), reduced=args.reduced)
    print(path)
    return 0

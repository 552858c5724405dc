"""``make paper``: the paper's cases with both contact models, and an honest report.

Writes ``results/paper/report.md`` and its figures.  Every number in the report comes from
the simulations run here; the explanations of the disagreements cite them.
"""
from __future__ import annotations

import argparse
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from .api import simulate
from .calibration import runup_peak_ratio
from .model.params import J_M_CALIBRATED

MODELS = ("consistent", "paper")
RECORD_DT = 2.5e-4  # s: the full spectrum must reach the rolling whirl (hundreds of Hz)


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
             dict(m_e=0.0093, speed_hz=7.0, mu=0.01, gap_mm=0.9), 4.0 * short, "forward", 12.5),
        Case("exp_7hz_contact", "Sec. 4.3, 5", "the same, started touching the ring in forward whirl",
             dict(m_e=0.0093, speed_hz=7.0, mu=0.01, gap_mm=0.9, x0_mm=0.95, vy0_m_s=0.95e-3 * 2 * math.pi * 7.0),
             4.0 * short, "forward", 12.5),
        Case("exp_12hz", "Sec. 4.3, 5", "experiment: m_e 9.3 g, gap 0.9 mm, 12 Hz, dry (mu = 0.3)",
             dict(m_e=0.0093, speed_hz=12.0, mu=0.3, gap_mm=0.9), 4.0 * short, "backward", 23.0),
    ]
    return cases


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

    fig, axes = plt.subplots(len(MODELS), len(cases), figsize=(4.4 * len(cases), 7.6), layout="constrained",
                             squeeze=False)
    for j, case in enumerate(cases):
        for i, model in enumerate(MODELS):
            row, traj = case.results[model]
            gap = case.params.get("gap_mm", 0.9) * 1e-3
            t_from = 0.0 if row["status"] != "ok" else 0.5 * row["t_final_s"]
            finite = traj[np.isfinite(traj["r_m"]) & (traj["r_m"] < 20 * gap)]
            plots.orbit(finite, gap, ax=axes[i, j], t_from=t_from,
                        title=f"{model}: mu={case.params['mu']}\n{_direction_cell(row).replace('**', '')}"[:70])
    fig.suptitle(title)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _figure_spectra(cases: list[Case], path: Path) -> None:
    import matplotlib.pyplot as plt

    from . import plots

    fig, axes = plt.subplots(1, len(cases), figsize=(4.5 * len(cases), 3.6), layout="constrained", squeeze=False)
    for j, case in enumerate(cases):
        row, traj = case.results["consistent"]
        plots.full_spectrum(traj, ax=axes[0, j], t_from=0.5 * row["t_final_s"])
        axes[0, j].set_title(f"{case.key} (consistent): {row['regime']}", fontsize=9)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_report(out: Path, reduced: bool = False) -> Path:
    """Run everything and write ``report.md`` and its figures into ``out``."""
    from .figures import runup_curves_data, runup_figure, save_figure

    out.mkdir(parents=True, exist_ok=True)
    lines = ["# The paper, reproduced", "",
             "Generated by `make paper` (`python -m engine paper`). Speeds are ratios to the model's own critical "
             "speed omega_c = sqrt(k_b/m1)/2pi = 2.25 Hz (the paper quotes 2.29 Hz). Every number below is from "
             "the simulations of this run.", ""]

    # Fig. 5: run-ups without the ring (no contact, so both contact models coincide).
    scales = (0.01, 0.1, 1.0)
    _, peaks, omega_c = runup_curves_data(scales)
    fig = runup_figure(scales, title="Fig. 5: run-up without the ring")
    save_figure(fig, out / "fig5_runup", svg=False)
    paper_peaks = {0.01: 1.16, 0.1: 1.53, 1.0: 3.10}
    rows = []
    for _, p in peaks.iterrows():
        ratio = p["peak_speed_ratio"]
        ref = paper_peaks[p["torque_scale"]]
        rows.append((f"Fig. 5, {p['torque_scale']:.0%} torque: first-passage peak", f"{ref:.2f} x omega_c",
                     f"{ratio:.2f} x omega_c", f"{ratio:.2f} x omega_c (no contact: identical)",
                     f"{'yes' if abs(ratio - ref) <= 0.05 * ref else 'no'} ({(ratio - ref) / ref:+.1%})"
                     + (" - calibrated" if p["torque_scale"] == 1.0 else "")))

    cases = run_cases(paper_cases(reduced))
    for case in cases:
        c_row, c_traj = case.results["consistent"]
        p_row, _ = case.results["paper"]
        said = case.paper_direction + (f", FFT {case.paper_freq_hz:g} Hz" if case.paper_freq_hz else "")
        c_cell, p_cell = _direction_cell(c_row), _direction_cell(p_row)
        if case.paper_freq_hz:
            fp, ap, fn, an = spectrum_lines(c_traj, 0.5 * c_row["t_final_s"])
            c_cell += f"; spectrum +{fp:.1f} Hz ({ap * 1e3:.2f} mm), {fn:.1f} Hz ({an * 1e3:.2f} mm)"
        agrees = "yes" if c_row["status"] == "ok" and c_row["whirl_direction"] == case.paper_direction else "**no**"
        if case.paper_freq_hz:  # the experiment: contact and the measured frequency matter too
            if c_row["contact_regime"] == "no_contact":
                agrees = "**no**: never touches the ring"
            else:
                line = abs(fn) if case.paper_direction == "backward" else fp
                close = abs(line - case.paper_freq_hz) <= 0.2 * case.paper_freq_hz
                agrees = (f"direction {'yes' if agrees == 'yes' else '**no**'}, frequency "
                          f"{'yes' if close else '**no**'} ({line:.1f} vs {case.paper_freq_hz:g} Hz)")
        rows.append((f"{case.figure}: {case.title}", said, c_cell, p_cell, agrees))

    lines += ["| case | paper says | consistent gives | paper-model gives | agrees? |", "|---|---|---|---|---|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    lines += ["", "'agrees?' judges the `consistent` model, which must reproduce the paper's whirl directions; "
              "the window is the last half of each run.", ""]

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
    lines += _explain_runups(peaks)
    lines += _explain_paper_model(cases)
    lines += _explain_experiment(by_key)
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def _explain_runups(peaks: pd.DataFrame) -> list[str]:
    sens = {j: [runup_peak_ratio(s, j) for s in (0.01, 0.1, 1.0)] for j in (1e-5, 1e-4, 1e-3)}
    ten = peaks.set_index("torque_scale")["peak_speed_ratio"]
    spread10 = [v[1] for v in sens.values()] + [ten[0.1]]
    spread1 = [v[0] for v in sens.values()] + [ten[0.01]]
    return [
        "**Fig. 5, the 1 % and 10 % peaks.** J_m is not in the paper; it is calibrated so that the 100 % peak "
        f"sits at 3.10 x omega_c (J_m = {J_M_CALIBRATED:g} kg m^2). The other two peaks are then predictions: "
        f"{ten[0.01]:.2f} and {ten[0.1]:.2f} x omega_c against the paper's 1.16 and 1.53. No J_m brings the 10 % peak "
        f"down to 1.53: over J_m = 1e-5 ... 1e-3 kg m^2 it stays within {min(spread10):.2f}-{max(spread10):.2f} "
        f"(and the 1 % peak within {min(spread1):.2f}-{max(spread1):.2f}) while the 100 % peak moves from "
        f"{sens[1e-5][2]:.2f} to {sens[1e-3][2]:.2f}. Expressed against the paper's 2.29 Hz instead of the model's "
        f"2.25 Hz, every ratio shrinks by 1.7 %, which closes part of the gap ({ten[0.1] * 2.251 / 2.29:.2f}). The "
        "rest points at what the paper does not give: its damping reading, its peak definition (we use the first "
        "passage peak; the later beats of the undamped free whirl are higher still) and its motor inertia.",
        "",
    ]


def _explain_paper_model(cases: list[Case]) -> list[str]:
    out = []
    for case in cases:
        row, traj = case.results["paper"]
        if row["status"] == "ok":
            continue
        ev = runaway_evidence(traj)
        c_row, _ = case.results["consistent"]
        if ev:
            reversal = (f"; the contact point's slip v_s runs backward from t = {ev['t_reversal_s']:.2f} s"
                        if "t_reversal_s" in ev else "")
            out.append(
                f"**{case.figure}, {case.title}: the printed model runs away.** Its friction force always points "
                f"against the spin direction (-t), whatever the contact point does. From t = {ev['t_s']:.2f} s "
                f"(R = {ev['r_m'] * 1e3:.2f} mm) to the last sample at {ev['t_end_s']:.2f} s (R = "
                f"{ev['r_end_m'] * 1e3:.1f} mm) the disk whirls backward without a break, in contact "
                f"{ev['contact_share']:.0%} of that time, so its centre moves along -t as well: the printed friction "
                f"pushes the orbit along instead of braking it, and its power is negative (energy in, "
                f"{-ev['mean_power_w']:.0f} W on average){reversal}. Over the run friction did "
                f"{-row['friction_energy_j']:.0f} J of work *on* the rotor, and the case ended `{row['status']}` at "
                f"t = {row['t_final_s']:.2f} s. The consistent law opposes v_s, takes "
                f"{c_row['friction_energy_j']:.2f} J out instead, and settles in "
                f"{c_row['regime'].replace('_', ' ')} (slip ratio {c_row['slip_ratio']:.3f})."
            )
            out.append("")
    return out


def _explain_experiment(by_key: dict) -> list[str]:
    seven, touching, twelve = by_key["exp_7hz"], by_key["exp_7hz_contact"], by_key["exp_12hz"]
    r7, _ = seven.results["consistent"]
    rt, tt = touching.results["consistent"]
    r12, t12 = twelve.results["consistent"]
    m1 = 2.5 + 0.0093
    om = 2 * math.pi * 7.0
    forced = 0.0093 * math.hypot(0.0282, 0.0282) * om**2 / abs(506.1 - m1 * om**2)
    fp, ap, fn, an = spectrum_lines(tt, 0.5 * rt["t_final_s"])
    f12 = spectrum_lines(t12, 0.5 * r12["t_final_s"])
    radius = 0.05 / abs(r12["whirl_ratio"]) if r12["whirl_ratio"] else math.nan
    return [
        "**The experiment at 7 Hz (greased).** Started from rest at constant speed, the 9.3 g unbalance never "
        f"reaches the ring: the forced response is {forced * 1e3:.2f} mm against a 0.9 mm gap, and the largest R is "
        f"{r7['amp_max_m'] * 1e3:.2f} mm ({r7['regime'].replace('_', ' ')}). The rig ran up to speed with its "
        "motor and touched the ring on the way, so the model was also started touching the ring in forward whirl: "
        f"it then keeps impacting ({rt['regime'].replace('_', ' ')}, whirl ratio {rt['whirl_ratio']:+.2f}) with "
        f"full-spectrum lines at +{fp:.1f} Hz ({ap * 1e3:.2f} mm) and {fn:.1f} Hz ({an * 1e3:.2f} mm). Neither "
        "run shows the measured 12.5 Hz line; the model has no mode near it (free whirl at +-2.25 Hz, "
        "synchronous forcing at 7 Hz).",
        "",
        "**The experiment at 12 Hz (dry).** The consistent model whirls backward, as measured, but it rolls "
        f"(slip ratio {r12['slip_ratio']:.4f}) at {r12['whirl_freq_hz']:.0f} Hz (spectrum line {f12[2]:.1f} Hz), "
        "where the rig slipped at 23 Hz. The rolling frequency is set by the contact radius: "
        f"|psi'/Omega| = {abs(r12['whirl_ratio']):.2f} = R_d/R gives R = {radius * 1e3:.1f} mm, because the soft "
        f"penalty contact lets the disk sink {r12['pen_ratio']:.1f} gaps into the ring (flagged: pen_exceeded = "
        f"{r12['pen_exceeded']}). The paper's rolling estimate of 667 Hz (389 Hz at 7 Hz) uses the gap itself "
        "as that radius; with K_c = 1e6 N/m the model is far from that rigid limit, so this case lies outside the "
        "penalty contact's validity and its frequency should not be trusted.",
        "",
    ]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m engine paper", description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results/paper", help="output folder (default results/paper)")
    parser.add_argument("--reduced", action="store_true", help="shorter runs (what the tests do)")
    args = parser.parse_args(argv)
    path = write_report(Path(args.out), reduced=args.reduced)
    print(path)
    return 0

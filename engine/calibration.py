"""Calibration of what the paper does not give: the motor-rotor inertia J_m and the ring's support.

**J_m** is chosen so that the 100 % run-up without the ring has its first-passage resonance
peak at 3.10 x omega_c (Fig. 5), omega_c being the model's own critical speed
sqrt(k_b / m1) / 2pi = 2.25 Hz.  The peak ratio falls monotonically as J_m grows (a
heavier motor accelerates more slowly) and saturates as J_m -> 0, where the disk side
J + m_e e^2 dominates, so a bisection in log J_m over [1e-5, 1e-2] kg m^2 finds it.

**The ring's support** (k_s, c_s) of the rig as built (``engine.rig``) is identified from the dry
measurement: at 12 Hz, dry, the rig whirled backward at 23 Hz, slipping (paper, section 4.3).  On a
flexible ring that is the dry whip, whose steady state has a closed form (``dry_whip_state``:
docs/closed_forms.md, section 6): for each support damping c_s one stiffness k_s puts it at 23 Hz, so
the measurement fixes a curve in (k_s, c_s), not a point, and the kinetic friction mu (the paper's
0.3 for its dry cases) moves the curve.  Along it the whip is stable (an attractor: its linearised
growth rate below zero) only above a least damping c_s*.  The fit takes twice that least damping, a
margin that keeps the measured whip an attractor a start from rest can reach, and the k_s that puts
the whip at 23 Hz there.

``python -m engine.calibration`` prints both: the calibrated J_m and what it predicts for the 1 % and
10 % run-ups (the paper: 1.16 and 1.53), and the support with what it predicts, the curve one
measurement leaves open and its dependence on mu (``python -m engine.calibration support`` or
``j_m`` for one of them).
"""
from __future__ import annotations

import math

import numpy as np

from .api import simulate
from . import rig

TARGET_RATIO = 3.10
RUNUP_T_END_S = {1.0: 6.0, 0.1: 20.0, 0.01: 60.0}


def runup_peak_ratio(torque_scale: float, J_m: float, **params) -> float:
    """First-passage peak speed / omega_c of a run-up without the ring."""
    row = simulate(drive="motor", ring=0, torque_scale=torque_scale, J_m=J_m,
                   t_end_s=RUNUP_T_END_S.get(torque_scale, 60.0), **params)
    return row["peak_speed_ratio"]


def calibrate_j_m(target: float = TARGET_RATIO, lo: float = 1e-5, hi: float = 1e-2, iterations: int = 30) -> float:
    """The J_m (kg m^2) whose 100 % run-up peaks at ``target`` x omega_c."""
    f_lo = runup_peak_ratio(1.0, lo) - target
    f_hi = runup_peak_ratio(1.0, hi) - target
    if f_lo * f_hi > 0:
        raise ValueError(f"target ratio {target} is not bracketed by J_m in [{lo}, {hi}]")
    for _ in range(iterations):
        mid = math.sqrt(lo * hi)
        f_mid = runup_peak_ratio(1.0, mid) - target
        if f_mid * f_lo > 0:
            lo, f_lo = mid, f_mid
        else:
            hi = mid
    return math.sqrt(lo * hi)


#: The dry measurement the support is fitted to (``engine.rig``: paper, section 4.3).
MEASURED_WHIP_HZ = rig.DRY_WHIP_HZ
DRY_SPEED_HZ, DRY_GAP_M, DRY_MU = rig.DRY_SPEED_HZ, rig.DRY_GAP_M, rig.DRY_MU
#: The fit's damping: this many times the least damping at which the measured whip is stable.
SUPPORT_DAMPING_MARGIN = 2.0
#: Where the fit looks (N/m, N s/m): far beyond any ring support of this rig on either side.
K_S_RANGE = (1e3, 1e7)
C_S_RANGE = (1.0, 1e3)


def _dry_rows(k_s, c_s, mu: float, rig_params: dict | None = None) -> np.ndarray:
    """Parameter rows of the dry measurement on the rig (``engine.rig``), one per (k_s, c_s) pair."""
    from .cases import param_vector, resolve_params
    from .model.params import NAMES
    base = {**(rig_params or rig.parameters()), "gap_m": DRY_GAP_M, "speed_hz": DRY_SPEED_HZ, "mu": mu}
    k_s, c_s = np.broadcast_arrays(np.atleast_1d(k_s), np.atleast_1d(c_s))
    rows = np.tile(param_vector(resolve_params(base)), (len(k_s), 1))
    rows[:, NAMES.index("k_s")], rows[:, NAMES.index("c_s")] = k_s, c_s  # the support alone differs from row to row
    return rows


def dry_whip(k_s, c_s, mu: float = DRY_MU, rig_params: dict | None = None, growth: bool = True) -> dict:
    """The closed-form dry whip at the measurement's conditions on supports (k_s, c_s) (arrays): its
    whirl (Hz, negative backward), growth rate (1/s; NaN unless ``growth``), normal force (N), the ring's
    and the disk's orbits (m) and the slip ratio."""
    from .metrics.predict import closed_form_inputs
    from .model.stator import flexible

    P = _dry_rows(k_s, c_s, mu, rig_params)
    omega = np.full(len(P), 2.0 * math.pi * DRY_SPEED_HZ)
    base, contact = closed_form_inputs(P, flexible)
    state = flexible.dry_whip_state(P, omega, base, contact)
    rate = flexible.dry_whip_growth(P, omega, state, base, contact) if growth else np.full(len(P), np.nan)
    return {"whirl_hz": state["whirl_hz"], "growth_per_s": rate, "fn_n": state["fn"],
            "ring_orbit_m": state["ring_orbit"], "orbit_m": state["orbit"], "slip": state["slip"]}


def support_stiffness(c_s: float, mu: float = DRY_MU, target_hz: float = MEASURED_WHIP_HZ,
                      rig_params: dict | None = None) -> float:
    """The support stiffness k_s (N/m) that puts the dry whip at ``target_hz`` on a support of damping
    ``c_s``: the whip's frequency rises with k_s, so a log scan over ``K_S_RANGE`` brackets it and a
    bisection refines it; NaN where no k_s does."""
    grid = np.geomspace(*K_S_RANGE, 81)
    miss = np.abs(dry_whip(grid, c_s, mu, rig_params, growth=False)["whirl_hz"]) - target_hz
    rises = np.flatnonzero(np.isfinite(miss[:-1]) & np.isfinite(miss[1:]) & (np.sign(miss[:-1]) != np.sign(miss[1:])))
    if not len(rises):
        return math.nan
    lo, hi = grid[rises[0]], grid[rises[0] + 1]
    below = miss[rises[0]] < 0.0
    for _ in range(45):  # the bracket's 1.12 to a relative 1e-14
        mid = math.sqrt(lo * hi)
        if (abs(dry_whip(mid, c_s, mu, rig_params, growth=False)["whirl_hz"][0]) - target_hz < 0.0) == below:
            lo = mid
        else:
            hi = mid
    return math.sqrt(lo * hi)


def least_stable_damping(mu: float = DRY_MU, target_hz: float = MEASURED_WHIP_HZ, rig_params: dict | None = None,
                         rounds: int = 30) -> float:
    """The least support damping c_s (N s/m) at which the whip at ``target_hz`` (on its ``support_stiffness``)
    is stable: the first stable damping of a log scan over ``C_S_RANGE``, refined by bisection in log c_s
    on the sign of its growth rate."""
    def stable(c):
        k = support_stiffness(c, mu, target_hz, rig_params)
        return math.isfinite(k) and dry_whip(k, c, mu, rig_params)["growth_per_s"][0] < 0.0

    scan = np.geomspace(*C_S_RANGE, 16)
    verdicts = [stable(c) for c in scan]
    if verdicts[0] or not any(verdicts):
        raise ValueError(f"the whip at {target_hz} Hz is {'stable' if verdicts[0] else 'unstable'} over the whole "
                         f"range c_s = {scan[0]:g} to {scan[-1]:g} N s/m: no least damping to fit")
    first = verdicts.index(True)
    lo, hi = scan[first - 1], scan[first]
    for _ in range(rounds):
        mid = math.sqrt(lo * hi)
        lo, hi = (lo, mid) if stable(mid) else (mid, hi)
    return hi


def fit_support(mu: float = DRY_MU, rig_params: dict | None = None) -> dict:
    """The support of the ring fitted to the dry measurement: ``c_s`` = ``SUPPORT_DAMPING_MARGIN`` x the least
    damping at which the measured whip is stable, ``k_s`` the stiffness that puts it at 23 Hz there, and
    the closed form's whip on that support."""
    c_least = least_stable_damping(mu, rig_params=rig_params)
    c_s = SUPPORT_DAMPING_MARGIN * c_least
    k_s = support_stiffness(c_s, mu, rig_params=rig_params)
    whip = {name: float(value[0]) for name, value in dry_whip(k_s, c_s, mu, rig_params).items()}
    return {"k_s": k_s, "c_s": c_s, "c_s_least": c_least, "mu": mu, **whip}


def rounded(value: float, digits: int = 2) -> float:
    """``value`` to ``digits`` significant figures: what the rig's constants keep of a fit."""
    return float(f"{value:.{digits - 1}e}")


def _print_support() -> None:
    fit = fit_support()
    k_s, c_s = rounded(fit["k_s"]), rounded(fit["c_s"])
    ring = rig.parameters()
    print(f"the ring's support, fitted to the dry whip (backward at {MEASURED_WHIP_HZ:g} Hz, slipping, at "
          f"{DRY_SPEED_HZ:g} Hz, gap {DRY_GAP_M * 1e3:g} mm, mu {DRY_MU:g}), on the rig's ring of {ring['m_s']:.3g} kg "
          f"and contact of {ring['K_c']:.3g} N/m (engine.rig):")
    print(f"  k_s = {fit['k_s']:.4g} N/m, c_s = {fit['c_s']:.4g} N s/m ({SUPPORT_DAMPING_MARGIN:g} x the least damping "
          f"at which the whip is stable, {fit['c_s_least']:.3g} N s/m); kept as k_s = {k_s:g}, c_s = {c_s:g} "
          f"(engine.rig: {rig.SUPPORT_K_S:g}, {rig.SUPPORT_C_S:g})")
    kept = {name: float(v[0]) for name, v in dry_whip(k_s, c_s).items()}
    print(f"  the closed form on it: whirl {kept['whirl_hz']:.2f} Hz, growth rate {kept['growth_per_s']:.1f} 1/s, "
          f"normal force {kept['fn_n']:.1f} N, ring orbit {kept['ring_orbit_m'] * 1e3:.2f} mm, disk orbit "
          f"{kept['orbit_m'] * 1e3:.2f} mm, slip ratio {kept['slip']:.3f}")
    row = simulate(rig="paper", k_s=k_s, c_s=c_s, mu=DRY_MU, gap_m=DRY_GAP_M, speed_hz=DRY_SPEED_HZ, t_end_s=4.0,
                   integrator="auto", rtol=1e-8, atol_pos=1e-13, atol_vel=1e-10)
    print(f"  simulated from rest (4 s, judged on [2, 4] s): {row['regime']}, whirl {row['whirl_freq_hz']:.2f} Hz, "
          f"slip ratio {row['slip_ratio']:.3f}, valid {row['valid']}, in the model's range {row['in_model_range']} "
          f"(model_max_hz {row['model_max_hz']:.1f})")
    print("what one measurement cannot pin down: the support's damping.  Along the curve of supports that put the "
          f"whip at {MEASURED_WHIP_HZ:g} Hz (mu {DRY_MU:g}):")
    print("  c_s (N s/m)  k_s (N/m)  growth (1/s)  F_n (N)  ring orbit (mm)")
    for c in (0.5 * fit["c_s_least"], fit["c_s_least"], fit["c_s"], 2.0 * fit["c_s"], 5.0 * fit["c_s"]):
        k = support_stiffness(c)
        w = {name: float(v[0]) for name, v in dry_whip(k, c).items()}
        print(f"  {c:11.3g}  {k:9.3g}  {w['growth_per_s']:12.1f}  {w['fn_n']:7.1f}  {w['ring_orbit_m'] * 1e3:15.2f}")
    print("and the friction, which the paper does not measure: the fit at other mu")
    for mu in (0.2, 0.4):
        other = fit_support(mu)
        print(f"  mu {mu:g}: k_s = {other['k_s']:.3g} N/m, c_s = {other['c_s']:.3g} N s/m (least {other['c_s_least']:.3g})")


def _print_j_m() -> None:
    j_m = calibrate_j_m()
    print(f"J_m = {j_m:.4g} kg m^2 puts the 100 % run-up peak at {TARGET_RATIO} x omega_c")
    for scale, paper in ((0.01, 1.16), (0.1, 1.53), (1.0, 3.10)):
        print(f"  {scale:>5.0%}: peak at {runup_peak_ratio(scale, j_m):.3f} x omega_c (paper {paper})")
    print("sensitivity of the predictions to J_m:")
    for j in (1e-5, 1e-4, j_m, 5e-4, 1e-3):
        ratios = ", ".join(f"{runup_peak_ratio(s, j):.3f}" for s in (0.01, 0.1, 1.0))
        print(f"  J_m = {j:.1e}: 1 %, 10 %, 100 % -> {ratios}")


def main(argv=None) -> int:
    """``python -m engine.calibration [j_m | support]``: both calibrations, or one."""
    import argparse

    parser = argparse.ArgumentParser(prog="python -m engine.calibration", description=__doc__.splitlines()[0])
    parser.add_argument("which", nargs="?", choices=("j_m", "support"), help="one calibration (default: both)")
    args = parser.parse_args(argv)
    if args.which in (None, "j_m"):
        _print_j_m()
    if args.which in (None, "support"):
        _print_support()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

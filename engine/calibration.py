"""Calibration of the motor-rotor inertia J_m, which the paper does not give.

J_m is chosen so that the 100 % run-up without the ring has its first-passage resonance
peak at 3.10 x omega_c (Fig. 5), omega_c being the model's own critical speed
sqrt(k_b / m1) / 2pi = 2.25 Hz.  The peak ratio falls monotonically as J_m grows (a
heavier motor accelerates more slowly) and saturates as J_m -> 0, where the disk side
J + m_e e^2 dominates, so a bisection in log J_m over [1e-5, 1e-2] kg m^2 finds it.

``python -m engine.calibration`` prints the calibrated value and what it predicts for the
1 % and 10 % run-ups (the paper: 1.16 and 1.53).
"""
from __future__ import annotations

import math

from .api import simulate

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


def main() -> None:
    j_m = calibrate_j_m()
    print(f"J_m = {j_m:.4g} kg m^2 puts the 100 % run-up peak at {TARGET_RATIO} x omega_c")
    for scale, paper in ((0.01, 1.16), (0.1, 1.53), (1.0, 3.10)):
        print(f"  {scale:>5.0%}: peak at {runup_peak_ratio(scale, j_m):.3f} x omega_c (paper {paper})")
    print("sensitivity of the predictions to J_m:")
    for j in (1e-5, 1e-4, j_m, 5e-4, 1e-3):
        ratios = ", ".join(f"{runup_peak_ratio(s, j):.3f}" for s in (0.01, 0.1, 1.0))
        print(f"  J_m = {j:.1e}: 1 %, 10 %, 100 % -> {ratios}")


if __name__ == "__main__":
    main()

"""The run-settings vector: solver tolerances, the time span and the analysis window.

Like the parameter vector, one ordered field list makes the index constants
(``S_<NAME>``).  One settings vector serves a whole sweep; it goes into every case id.
"""
from __future__ import annotations

from .._jit import plugin_points
from ..layout import check_indices
from ..model.params import Field

#: The entry-point group an integrator of another distribution registers under: the entry point's
#: name is the ``integrator`` setting's value, its value the module (``engine.integrator.protocol``).
PLUGIN_GROUP = "rubmap.integrators"
_BUILT_IN = ("rkf45", "auto", "rodas4", "dop853", "bdf")
#: The module of each integrator a run can use, by name: a built-in one is ``engine.integrator.<name>``.
_PLUGINS = plugin_points(PLUGIN_GROUP)
INTEGRATOR_MODULES = {**{name: f"{__package__}.{name}" for name in _BUILT_IN}, **dict(_PLUGINS)}
if len(INTEGRATOR_MODULES) != len(_BUILT_IN) + len(_PLUGINS):
    raise ImportError(f"an integrator registered under {PLUGIN_GROUP!r} takes a built-in one's name: "
                      f"{[name for name, _ in _PLUGINS]}")
#: The integrators a run can use (the ``integrator`` setting), by name -> code; a plugin's after the
#: built-in ones, in the order of their names.
INTEGRATORS = {name: code for code, name in enumerate(INTEGRATOR_MODULES)}
INTEGRATOR_RKF45 = INTEGRATORS["rkf45"]
INTEGRATOR_AUTO = INTEGRATORS["auto"]
INTEGRATOR_RODAS4 = INTEGRATORS["rodas4"]
INTEGRATOR_DOP853 = INTEGRATORS["dop853"]
INTEGRATOR_BDF = INTEGRATORS["bdf"]

SETTINGS: tuple[Field, ...] = (
    Field(
        "integrator",
        float(INTEGRATOR_RKF45),
        "name",
        "rkf45 (the paper's explicit method throughout), dop853 (Dormand-Prince's explicit 8th-order "
        "method throughout), rodas4 (the L-stable Rosenbrock method throughout), bdf (the variable-order "
        "BDF/NDF method throughout) or auto (DOP853, switching to BDF where a stiffness test fires or the "
        "contact lasts, for as long as BDF advances more time per attempt; see docs/numerics.md)",
    ),
    Field("rtol", 1e-6, "-", "relative tolerance"),
    Field("atol_pos", 1e-9, "m, rad", "absolute tolerance on x, y and phi"),
    Field("atol_vel", 1e-6, "m/s, rad/s", "absolute tolerance on x', y', theta' and phi'"),
    Field("h_max_s", 1e-2, "s", "largest step"),
    Field("h0_s", 0.0, "s", "first step; 0 chooses it automatically"),
    Field("t_end_s", 5.0, "s", "simulated time"),
    Field("max_steps", 5.0e6, "-", "budget of step attempts (accepted + rejected)"),
    Field("fifth_order", 1.0, "0/1", "rkf45: 1 propagates the 5th-order solution, 0 the 4th-order one"),
    Field(
        "impact_step_fraction",
        0.25,
        "-",
        "while the disk approaches the ring, a step may end at most this fraction of the "
        "contact time pi sqrt(m1/K_c) past the predicted touch-down, so no impact is stepped over",
    ),
    Field("window_start_fraction", 0.5, "-", "the analysis window is [fraction * t_end, t_end]; with a "
          "stop_speed_ratio, it starts once the spin speed reaches this fraction of the target"),
    Field(
        "settle_window_s",
        0.0,
        "s",
        "judge whether the motion has settled on consecutive windows of this length (0: not judged); "
        "settled once three in a row agree within settle_tolerance",
    ),
    Field("settle_tolerance", 0.02, "-", "relative agreement of consecutive windows' mean R and whirl ratio, "
          "and absolute agreement of their contact shares, for the motion to count as settled"),
    Field(
        "settle_stop",
        0.0,
        "0/1",
        "1: a case that settles before its analysis window stops early: the window then opens where it "
        "settled and lasts two settle windows (t_end_s is the most time it may take); if a later settle window "
        "disagrees, the stop is off and the window the configured one again",
    ),
    Field(
        "stop_speed_ratio",
        0.0,
        "-",
        "a motor run-up ends once the spin speed reaches this multiple of the model's critical speed "
        "(0: it runs to t_end_s, which is otherwise the most time it may take)",
    ),
    Field("stop_speed_hz", 0.0, "Hz", "the same target as a spin speed in Hz (give one of the two)"),
    Field(
        "hold_s",
        0.0,
        "s",
        "a motor run-up that reaches its speed target is then held there, as a speed controller holds a rig's "
        "motor, for this long, and judged on the hold (its window: window_start_fraction of the hold onwards); "
        "0: the run-up ends on its target.  t_end_s caps the run-up alone",
    ),
    Field(
        "onset_revolutions",
        3.0,
        "rev",
        "backward whirl has set in once the disk centre has whirled this many revolutions backward "
        "without turning forward by more than a quarter turn (backward_onset_s)",
    ),
    Field(
        "peak_drop_fraction",
        0.2,
        "-",
        "the resonance (first-passage) peak is the running maximum of R until, once the spin "
        "speed is past the critical speed, R first falls this fraction below it; the later "
        "beats of the undamped free whirl are not the resonance",
    ),
    Field(
        "stop_beyond_model_s",
        0.0,
        "s",
        "a case stops once its whirl, its impact rate or its ring's whirl has stayed above the model's frequency "
        "range (the row's model_max_hz) in contact for this long, judged on that last stretch (beyond_model_stop_s; "
        "docs/validity.md); 0: every case runs to its end",
    ),
)

#: Settings given by name, stored as the float of their code (as ``engine.model.params.ENUMS``).
SETTING_ENUMS = {"integrator": INTEGRATORS}

SETTING_NAMES = tuple(f.name for f in SETTINGS)
N_SETTINGS = len(SETTINGS)
SETTING_DEFAULTS = {f.name: f.default for f in SETTINGS}
(
    S_INTEGRATOR, S_RTOL, S_ATOL_POS, S_ATOL_VEL, S_H_MAX_S, S_H0_S, S_T_END_S, S_MAX_STEPS,
    S_FIFTH_ORDER, S_IMPACT_STEP_FRACTION, S_WINDOW_START_FRACTION, S_SETTLE_WINDOW_S,
    S_SETTLE_TOLERANCE, S_SETTLE_STOP, S_STOP_SPEED_RATIO, S_STOP_SPEED_HZ, S_HOLD_S, S_ONSET_REVOLUTIONS,
    S_PEAK_DROP_FRACTION, S_STOP_BEYOND_MODEL_S,
) = range(N_SETTINGS)
check_indices(globals(), "S_", SETTING_NAMES)

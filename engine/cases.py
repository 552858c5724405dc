"""Build and validate parameter and settings vectors from names.

This is where a case's names meet the kernels' vectors: units are resolved (``*_mm`` for
any ``*_m`` length), enumerations are turned into codes, damping ratios into
coefficients, and every value is checked before anything runs.  Errors are
``ValueError`` messages that name the parameter and the value.
"""
from __future__ import annotations

import decimal
import difflib
import functools
import math
from collections.abc import Mapping

import numpy as np

from .integrator.settings import SETTING_DEFAULTS, SETTING_ENUMS, SETTING_NAMES
from . import rig
from .metrics.online import SETTLE_PAIRS
from ._jit import entry
from .model.contact.forces import prepare
from .model.field import bound_check
from .model.motor import NO_LOAD_SPEED
from .model.contact.registry import LAWS
from .model.params import BOUNDS, DEFAULTS, ENUMS, MEMORY_START, N_MEMORY, NAMES, RING_NONE
from .model.rotor import (
    CONTACT_MODELS,
    CONTACT_PAPER,
    DRIVE_CONSTANT_SPEED,
    DRIVE_MOTOR,
    FRICTIONS,
    FRICTION_COULOMB,
    MATERIAL_NONE,
)
from .model.stator.registry import STATORS

DAMPING_RATIOS = ("zeta_b", "zeta_t")
#: Settled means this many consecutive settle windows agree.
SETTLE_WINDOWS = SETTLE_PAIRS + 1

#: Each bounded parameter's rule (``Field.bound``) and its predicate; the damping ratios too.
_BOUNDS = {**BOUNDS, **{ratio: ">= 0" for ratio in DAMPING_RATIOS}}
_CHECKS = {name: bound_check(bound) for name, bound in _BOUNDS.items()}


def _suggest(name: str, known) -> str:
    close = difflib.get_close_matches(name, list(known), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


#: A rig (``engine.rig``): ``rig = "paper"`` gives a case the parameters of the paper's rig as built,
#: under those it is given by name; ``ring_width_m`` (or ``_mm``) is an input of the rig (its ring's
#: width, which sets the ring's mass and the contact's stiffness and width), not a parameter.
RIG_KEYS = ("rig", "ring_width_m")
RIGS = ("paper",)
#: Names a case takes that are not fields of the parameter vector.
OTHER_NAMES = DAMPING_RATIOS + RIG_KEYS


@functools.lru_cache(maxsize=4096)  # a sweep resolves the same few names for every case
def canonical_name(name: str, known=NAMES) -> tuple[str, float]:
    """Resolve a name with its unit to (field name, factor to SI); ``gap_mm`` -> ("gap_m", 1e-3)."""
    names = (*known, *OTHER_NAMES)
    if name in names:
        return name, 1.0
    if name.endswith("_mm") and name[:-3] + "_m" in names:
        return name[:-3] + "_m", 1e-3
    if name.endswith("_mm_s") and name[:-5] + "_m_s" in names:
        return name[:-5] + "_m_s", 1e-3
    raise ValueError(f"unknown parameter {name!r}{_suggest(name, names)}")


def rig_parameters(values: Mapping[str, object]) -> dict[str, object]:
    """The parameters a case's ``rig`` (and ``ring_width_m``, SI) gives it, by engine name: {} without a
    rig.  ``ValueError`` for an unknown rig, or a ring width without one."""
    if "rig" not in values:
        if "ring_width_m" in values:
            raise ValueError("parameter 'ring_width_m' is the width of a rig's ring, and no rig is given: add "
                             f"rig = {RIGS[0]!r} (engine.rig), or give the ring's m_s and the contact's K_c yourself")
        return {}
    if not isinstance(values["rig"], str) or values["rig"] not in RIGS:
        raise ValueError(f"parameter 'rig' must be one of {list(RIGS)}, got {values['rig']!r}")
    return rig.parameters(ring_width_m=float(values.get("ring_width_m", rig.RING_WIDTH_M)))


#: The choices that decide which other parameters a case reads (``ignored_parameters``).
STRUCTURAL = ("drive", "ring", "contact_model", "contact_law", "friction", "material")
_SLIP_FRICTION_FIELDS = ("friction", "mu_static", "v_stribeck_m_s", "v_eps_m_s")
_STRIBECK_FIELDS = ("mu_static", "v_stribeck_m_s")
#: What the rig's strength limits read, and only they (``engine.metrics.limits``).
_MATERIAL_FIELDS = ("youngs_modulus_pa", "poisson_ratio", "yield_strength_pa", "shaft_diameter_m", "contact_width_m")
_CONTACT_FIELDS = ("mu", "contact_model", "contact_law", "contact_width_m", *_SLIP_FRICTION_FIELDS,
                   *(field.name for law in LAWS for field in law.FIELDS), *(key for law in LAWS for key in law.ENUMS))


def _choice(name: str, code: float) -> str:
    names = {c: n for n, c in ENUMS[name].items()}
    return f"{name} = {names.get(int(code), code)!r}"


def ignored_parameters(values: Mapping[str, float]) -> dict[str, str]:
    """The parameters a case with these choices (``STRUCTURAL``, as codes; the rest defaulted)
    never reads, each with the choice that makes it so ("drive = 'motor'").

    One rule for every entry point: ``engine.simulate``, ``rubmap run``, a config's axes, fixed
    parameters and boundary axis.  Such a parameter changes nothing but the case id.
    """
    choice = {name: float(values.get(name, DEFAULTS[name])) for name in STRUCTURAL}
    ignored: dict[str, str] = {}

    def ignore(names, why):
        for name in names:
            ignored.setdefault(name, why)

    if choice["drive"] == DRIVE_MOTOR:
        ignore(("speed_hz", "drive_response_s"), _choice("drive", choice["drive"]))
    elif choice["drive"] == DRIVE_CONSTANT_SPEED:
        ignore(("torque_scale", "J_m", "drive_response_s"), _choice("drive", choice["drive"]))
    if choice["material"] == MATERIAL_NONE:
        ignore(_MATERIAL_FIELDS, _choice("material", MATERIAL_NONE) + " (the rig's strength is not judged)")
    stator_fields = tuple(field.name for stator in STATORS for field in stator.FIELDS)
    if choice["ring"] == RING_NONE:
        ignore((*_CONTACT_FIELDS, *stator_fields), _choice("ring", RING_NONE) + " (no contact at all)")
    for code, stator in enumerate(STATORS, start=1):
        if code != choice["ring"]:
            ignore((f.name for f in stator.FIELDS), _choice("ring", choice["ring"]))
    for code, law in enumerate(LAWS):
        if code != choice["contact_law"]:
            ignore((*(f.name for f in law.FIELDS), *law.ENUMS), _choice("contact_law", choice["contact_law"]))
    if choice["contact_model"] == CONTACT_PAPER:
        ignore(_SLIP_FRICTION_FIELDS, _choice("contact_model", CONTACT_PAPER) + " (friction against the spin at any "
               "slip)")
    elif choice["friction"] == FRICTION_COULOMB:
        ignore(_STRIBECK_FIELDS, _choice("friction", FRICTION_COULOMB))
    return ignored


def refuse_ignored(given: Mapping[str, object], params: Mapping[str, float]) -> None:
    """``ValueError`` for a parameter given that the case (``params``, resolved) never reads."""
    ignored = ignored_parameters(params)
    for raw in given:
        name = canonical_name(raw)[0]
        if name in ignored:
            raise ValueError(f"parameter {raw!r} is ignored under {ignored[name]}, so it would change nothing but the "
                             f"case id: leave it out (or choose what reads it)")


def to_si(value: float, factor: float) -> float:
    """``value`` in a named unit times its ``factor`` to SI, rounded once from the decimals as written:
    ``gap_mm = 0.9`` is ``gap_m`` 0.0009, the double ``float("0.0009")``, which ``df.gap_m == 0.0009``
    finds; ``0.9 * 1e-3`` would be 0.0009000000000000001."""
    if factor == 1.0:
        return value
    return float(decimal.Decimal(repr(float(value))) * decimal.Decimal(repr(factor)))


def _number(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"parameter {name!r} must be a number, got {value!r}")
    try:
        value = float(value)
    except OverflowError:  # an int too large for a float
        value = math.inf
    if not math.isfinite(value):
        raise ValueError(f"parameter {name!r} must be finite, got {value!r}")
    return value


def _enum_code(kind: str, name: str, value, codes: Mapping[str, int]) -> float:
    """The code of an enumerated value given by name or by code."""
    if isinstance(value, str):
        if value not in codes:
            raise ValueError(f"{kind} {name!r} must be one of {sorted(codes)}, got {value!r}")
        return float(codes[value])
    code = _number(name, value)
    if code not in codes.values():
        raise ValueError(f"{kind} {name!r} must be one of {sorted(codes)}, got {value!r}")
    return code


def resolve_params(given: Mapping[str, object]) -> dict[str, float]:
    """Full SI parameter dict from user names: defaults filled, units and enums resolved.

    Raises
    ------
    ValueError
        For an unknown name, a duplicate (``gap_m`` and ``gap_mm``), a wrong type, a
        non-finite or out-of-range value, or a damping given both ways.
    """
    values, source, rig_given = _given_values(given)
    for ratio, coeff in (("zeta_b", "c_b"), ("zeta_t", "c_t")):
        if ratio in values and coeff in values:
            raise ValueError(f"give either {coeff!r} or {ratio!r}, not both")
    _with_rig_values(values, source, rig_given)
    params = {**DEFAULTS, **{k: v for k, v in values.items() if k in DEFAULTS}}
    for name, value in values.items():  # the defaults meet their bounds (tests/test_params.py)
        if name in _CHECKS and not _CHECKS[name](value):
            raise ValueError(f"parameter {source[name]!r} must be {_BOUNDS[name]}, got {given.get(source[name], value)!r}")
    _check_together(params, given)
    # Damping ratios: c_b = 2 zeta_b sqrt(k_b m1) for the bending mode, c_t = 2 zeta_t
    # sqrt(k_t J_disk) for torsion of the disk (inertia J + m_e e^2) against the shaft.
    m1 = params["m_d"] + params["m_e"]
    if "zeta_b" in values:
        params["c_b"] = 2.0 * values["zeta_b"] * math.sqrt(params["k_b"] * m1)
    if "zeta_t" in values:
        j_disk = params["J"] + params["m_e"] * (params["ex_m"] ** 2 + params["ey_m"] ** 2)
        params["c_t"] = 2.0 * values["zeta_t"] * math.sqrt(params["k_t"] * j_disk)
    return params


def _given_values(given: Mapping[str, object]) -> tuple[dict, dict, dict]:
    """(values in SI by canonical name, the name each was given as, the rig's own keys): every
    given name once, numbers and enum names read."""
    values: dict[str, float] = {}
    source: dict[str, str] = {}
    rig_given: dict[str, object] = {}
    for raw, value in given.items():
        name, factor = canonical_name(raw)
        if name in source:
            raise ValueError(f"parameter {name!r} given twice: as {source[name]!r} and as {raw!r}")
        source[name] = raw
        if name == "ring_width_m":
            width = _number(raw, value)
            if not 0.0 < to_si(width, factor) <= 1.0:
                raise ValueError(f"parameter {raw!r} must be a width in (0, 1] m, got {value!r}")
            rig_given[name] = to_si(width, factor)
        elif name == "rig":
            rig_given[name] = value
        elif name in ENUMS:
            values[name] = _enum_code("parameter", raw, value, ENUMS[name])
        else:
            values[name] = to_si(_number(raw, value), factor)
    return values, source, rig_given


def _with_rig_values(values: dict, source: dict, rig_given: dict) -> None:
    """Write a rig's values (``rig_parameters``) into ``values`` under the case's own, leaving out
    those the case's choices never read, so that they change no case id."""
    from_rig = rig_parameters(rig_given)
    if from_rig and "ring" in values:
        raise ValueError("parameter 'ring' is given with a rig, whose ring is its own (flexible, on its support: "
                         "engine.rig): leave one of them out")
    if not from_rig:
        return
    chosen = {k: values[k] if k in values else _enum_code("parameter", k, from_rig.get(k, DEFAULTS[k]), ENUMS[k])
              for k in STRUCTURAL}
    unread = ignored_parameters(chosen)
    for name, value in from_rig.items():
        if name not in values and name not in unread:
            values[name] = _enum_code("parameter", name, value, ENUMS[name]) if name in ENUMS else float(value)
            source[name] = name


def _check_together(params: dict, given: Mapping[str, object]) -> None:
    """The checks that read several parameters at once: a set speed, Stribeck friction's model, the
    divergence radius, the contact law's own, and the start inside that radius."""
    if params["drive"] != DRIVE_MOTOR and not params["speed_hz"] > 0.0:
        raise ValueError(f"parameter 'speed_hz' must be > 0 under {_choice('drive', params['drive'])}, got "
                         f"{given.get('speed_hz', params['speed_hz'])!r}")
    if params["friction"] == FRICTIONS["stribeck"] and params["contact_model"] == CONTACT_MODELS["paper"]:
        raise ValueError("parameter 'friction' = 'stribeck' needs contact_model = 'consistent': the printed law's "
                         "friction does not depend on the slip speed")
    if params["diverge_radius_m"] <= params["gap_m"]:
        raise ValueError(
            f"parameter 'diverge_radius_m' ({params['diverge_radius_m']!r}) must exceed the gap ({params['gap_m']!r})"
        )
    problem = LAWS[int(params["contact_law"])].check(params) if params["ring"] != RING_NONE else None
    if problem:
        raise ValueError(problem)
    start_radius = math.hypot(params["x0_m"], params["y0_m"])
    if not start_radius < params["diverge_radius_m"]:
        raise ValueError(f"the initial position (x0_m, y0_m) lies {start_radius!r} m from the centre, not inside "
                         f"diverge_radius_m ({params['diverge_radius_m']!r}): the case would end before it starts")


def param_vector(params: Mapping[str, float]) -> np.ndarray:
    """Vector of a resolved parameter dict (``resolve_params``), in field order, with the contact
    law's memory slots after the fields, as a case starts."""
    p = np.array([params[name] for name in NAMES] + [MEMORY_START] * N_MEMORY, dtype=np.float64)
    entry(prepare)(p)
    return p


#: The shortest ``stop_beyond_model_s``: a check's span is a fifth of it, and must hold whirls and
#: impacts of a few tens of Hz (a 0.2 s hold mislabelled one of 23 rolling cells; 0.5 s none).
STOP_BEYOND_MIN_S = 0.1


def resolve_settings(given: Mapping[str, object]) -> dict[str, float]:
    """Full settings dict from user names, validated."""
    settings = dict(SETTING_DEFAULTS)
    for name, value in given.items():
        if name not in SETTING_DEFAULTS:
            raise ValueError(f"unknown setting {name!r}{_suggest(name, SETTING_NAMES)}")
        if name in SETTING_ENUMS:
            settings[name] = _enum_code("setting", name, value, SETTING_ENUMS[name])
            continue
        settings[name] = _number(name, value)
    checks = {
        "rtol": lambda v: 0.0 < v < 1.0,
        "atol_pos": lambda v: v > 0.0,
        "atol_vel": lambda v: v > 0.0,
        "h_max_s": lambda v: v > 0.0,
        "h0_s": lambda v: v >= 0.0,
        "t_end_s": lambda v: v > 0.0,
        "max_steps": lambda v: v >= 1.0 and v == int(v),
        "fifth_order": lambda v: v in (0.0, 1.0),
        "impact_step_fraction": lambda v: v > 0.0,
        "window_start_fraction": lambda v: 0.0 <= v < 1.0,
        "onset_revolutions": lambda v: v > 0.0,
        "stop_speed_ratio": lambda v: v >= 0.0,
        "stop_speed_hz": lambda v: v >= 0.0,
        "hold_s": lambda v: 0.0 <= v <= 1e4,
        "settle_window_s": lambda v: v >= 0.0,
        "settle_tolerance": lambda v: 0.0 < v < 1.0,
        "settle_stop": lambda v: v in (0.0, 1.0),
        "peak_drop_fraction": lambda v: 0.0 < v < 1.0,
        "stop_beyond_model_s": lambda v: v == 0.0 or STOP_BEYOND_MIN_S <= v <= 1e4,
    }
    rules = {
        "rtol": "in (0, 1)", "atol_pos": "> 0", "atol_vel": "> 0", "h_max_s": "> 0",
        "h0_s": ">= 0", "t_end_s": "> 0", "max_steps": "a whole number >= 1",
        "fifth_order": "0 or 1", "impact_step_fraction": "> 0",
        "window_start_fraction": "in [0, 1)", "peak_drop_fraction": "in (0, 1)", "onset_revolutions": "> 0",
        "stop_speed_ratio": ">= 0", "stop_speed_hz": ">= 0", "hold_s": "in [0, 1e4]", "settle_window_s": ">= 0", "settle_tolerance": "in (0, 1)",
        "settle_stop": "0 or 1", "stop_beyond_model_s": f"0 (off) or in [{STOP_BEYOND_MIN_S:g}, 1e4] s",
    }
    for name, ok in checks.items():
        if not ok(settings[name]):
            raise ValueError(f"setting {name!r} must be {rules[name]}, got {given.get(name, settings[name])!r}")
    if settings["stop_speed_ratio"] > 0.0 and settings["stop_speed_hz"] > 0.0:
        raise ValueError("give the run-up's speed target once: 'stop_speed_ratio' or 'stop_speed_hz'")
    if settings["hold_s"] > 0.0 and not (settings["stop_speed_ratio"] > 0.0 or settings["stop_speed_hz"] > 0.0):
        raise ValueError(f"setting 'hold_s' = {settings['hold_s']!r} s holds a run-up at its speed target, and there "
                         "is none: give 'stop_speed_hz' or 'stop_speed_ratio'")
    if settings["settle_window_s"] > 0.0 and (settings["stop_speed_ratio"] > 0.0 or settings["stop_speed_hz"] > 0.0):
        raise ValueError("setting 'settle_window_s' judges a steady state; a run-up to 'stop_speed_ratio' has none: "
                         "give one of them")
    if settings["settle_window_s"] > 0.0 and SETTLE_WINDOWS * settings["settle_window_s"] > settings["t_end_s"]:
        raise ValueError(f"setting 'settle_window_s' = {settings['settle_window_s']!r} s: settling needs "
                         f"{SETTLE_WINDOWS} windows in a row to agree, and t_end_s = {settings['t_end_s']!r} s holds "
                         f"fewer, so every case would be not_settled: shorten the window or run longer")
    if "settle_tolerance" in given and settings["settle_window_s"] == 0.0:
        raise ValueError("setting 'settle_tolerance' needs a settle window (settle_window_s > 0): without one "
                         "nothing is judged, and the tolerance would be ignored")
    span_s = settings["t_end_s"] + settings["hold_s"]
    if settings["stop_beyond_model_s"] >= span_s:
        raise ValueError(f"setting 'stop_beyond_model_s' = {settings['stop_beyond_model_s']!r} s: a case runs at most "
                         f"t_end_s + hold_s = {span_s!r} s, so none could stop beyond the model's range: give a "
                         f"shorter hold, or 0 to run every case to its end")
    if settings["settle_stop"] == 1.0 and settings["settle_window_s"] == 0.0:
        raise ValueError("setting 'settle_stop' needs 'settle_window_s' > 0 to judge when the motion has settled")
    return settings


def refuse_stop_without_range(settings: Mapping[str, float], rings, thresholds: Mapping[str, float]) -> None:
    """``ValueError`` for ``stop_beyond_model_s`` where a case has no range to leave: a stator ``none``
    among ``rings`` (the ring codes of the cases), which has no contact, or a ``model_max_hz`` threshold,
    which replaces the row's own limit, the one the stop holds a case against, after the run."""
    hold = settings["stop_beyond_model_s"]
    if not hold > 0.0:
        return
    if RING_NONE in rings:
        raise ValueError(f"setting 'stop_beyond_model_s' = {hold!r} s stops a case that has stayed beyond the model's "
                         f"range in contact; ring = 'none' has no contact, so no case could: leave it out")
    if thresholds.get("model_max_hz", 0.0) > 0.0:
        raise ValueError(f"setting 'stop_beyond_model_s' = {hold!r} s stops a case on its row's own limit "
                         f"(model_max_hz, the shaft and disk's mode); the threshold model_max_hz = "
                         f"{thresholds['model_max_hz']!r} Hz replaces that limit after the run: give one of the two")


def run_up_target_hz(settings: Mapping[str, float], critical_hz: float) -> float:
    """The spin speed (Hz) a run-up ends on: ``stop_speed_hz``, or ``stop_speed_ratio`` x the model's
    critical speed ``critical_hz``; 0 for none."""
    return settings["stop_speed_hz"] or settings["stop_speed_ratio"] * critical_hz


def check_run_up_target(settings: Mapping[str, float], critical_hz: float) -> None:
    """``ValueError`` for a speed target at or above the motor's no-load speed: the motor could never
    reach it, and every run-up would end on its cap, judged on nothing but the motor's curve."""
    target = run_up_target_hz(settings, critical_hz)
    no_load_hz = NO_LOAD_SPEED / (2.0 * math.pi)
    if target >= no_load_hz:
        name = "stop_speed_hz" if settings["stop_speed_hz"] else "stop_speed_ratio"
        raise ValueError(f"setting {name!r} asks for {target:.4g} Hz, at or above the motor's no-load speed "
                         f"{no_load_hz:.4g} Hz, where its torque falls to zero: no run-up could reach it")


def critical_speed_hz(params: Mapping[str, float]) -> float:
    """The model's own critical speed sqrt(k_b / (m_d + m_e)) / 2pi of a resolved parameter dict."""
    return math.sqrt(params["k_b"] / (params["m_d"] + params["m_e"])) / (2.0 * math.pi)


def settings_vector(settings: Mapping[str, float]) -> np.ndarray:
    return np.array([settings[name] for name in SETTING_NAMES], dtype=np.float64)


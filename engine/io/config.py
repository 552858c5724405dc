"""Sweep configs: a TOML file read with ``tomllib`` into a frozen dataclass, validated up front.

A config names the sweep and holds fixed parameters, solver settings, classification
thresholds and one or more sub-grids (``[[grid]]``), each the product of its axes::

    name = "friction"
    block_size = 128                  # cases per dask task and Parquet part

    [fixed]                           # any model parameter, by name with its unit
    gap_mm = 0.9

    [solver]                          # engine.integrator.settings.SETTINGS
    t_end_s = 4.0

    [classify]                        # engine.metrics.classify.THRESHOLDS
    rolling_slip_max = 0.1

    [[grid]]
    name = "constant_speed"
    drive = "constant_speed"          # or "controlled" (within the motor's torque), "motor" (run-up from rest)
    [grid.fixed]                      # overrides of [fixed] for this grid
    [grid.solver]                     # overrides of [solver] for this grid
    [grid.axes]
    mu = { start = 0.0, stop = 0.4, num = 9 }            # linear range, both ends included
    gap_mm = [0.5, 0.9, 2.0]                            # a list of values
    speed_hz = { start = 1.0, stop = 12.0, num = 8, scale = "log" }

Every problem (an unknown key, a wrong type, an empty or non-finite range, an impossible
value, an axis the grid's drive ignores) raises ``ConfigError`` naming the file, the key
and the value, before anything runs.
"""
from __future__ import annotations

import hashlib
import itertools
import json
import math
import tomllib
import unicodedata
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..cases import (
    RIG_KEYS,
    STRUCTURAL,
    canonical_name,
    check_run_up_target,
    refuse_stop_without_range,
    critical_speed_hz,
    ignored_parameters,
    resolve_params,
    resolve_settings,
    rig_parameters,
    run_up_target_hz,
    to_si,
)
from ..integrator.settings import SETTING_NAMES
from ..metrics.classify import THRESHOLDS, check_thresholds
from ..model.params import DEFAULTS, ENUMS, RING_NONE
from ..model.rotor import DRIVES
from ..model.same_math import geomspace, same
from ..model.stator.registry import stator_of

TOP_KEYS = {"name", "description", "block_size", "output", "max_cases", "fixed", "solver", "classify", "grid",
            "initial", "ensemble", "boundary", "hysteresis"}
ENSEMBLE_KEYS = {"replicas", "perturb_mm", "perturb_m"}
REPLICA = "replica"
#: The most replicas a cell may have.
MAX_REPLICAS = 10_000
INITIAL_KEYS = {"radius_mm", "radius_m", "angle_deg", "whirl_ratio", "whirl_hz", "rolling"}
INITIAL_FIELDS = ("x0_m", "y0_m", "vx0_m_s", "vy0_m_s", "theta0_rad", "phi0_rad", "phidot0_rad_s")
REST = "rest"
GRID_KEYS = {"name", "drive", "fixed", "solver", "axes"}
RANGE_KEYS = {"start", "stop", "num", "scale"}
BOUNDARY_KEYS = {"axis", "start", "stop", "coarse", "tolerance", "predicate", "level", "valid_only"}
PREDICATES = ("backward", "contact", "regime", "p_backward")

DEFAULT_BLOCK_SIZE = 128
#: More cases than this need ``max_cases`` raised in the config: a typo like num = 1000000
#: would otherwise start a run of weeks (or hang expanding it).
DEFAULT_MAX_CASES = 10_000_000
#: A name becomes a folder (``results/<name>``) or part of a file name (grids, initial states).
NAME_MAX = 100
#: The largest config file: real ones are a few kB; its text is kept, once, in every manifest.
CONFIG_MAX_BYTES = 1 << 20
#: The longest string value (a description, an output path, a name): a whole page of text.
STRING_MAX = 4096
#: A boundary bracket narrower than this share of the search range, or of the values' own
#: size, is below what halving in float64 can resolve in a sane number of rounds.
BOUNDARY_TOLERANCE_FLOOR = 1e-9


class ConfigError(ValueError):
    """A config problem, with the file, the key and the value in its message."""


@dataclass(frozen=True)
class Axis:
    key: str  # as written, e.g. "gap_mm"
    field: str  # the parameter, e.g. "gap_m"
    values: tuple  # as written (user units, or enum names)


@dataclass(frozen=True)
class InitialState:
    """A named start: the disk centre at ``radius_m`` (angle ``angle_deg``), whirling at
    ``whirl_ratio`` x the spin speed, or at ``whirl_hz``, or rolling (psi' = -R_d Omega / R)."""

    name: str
    radius_m: float = 0.0
    angle_deg: float = 0.0
    whirl_ratio: float | None = None
    whirl_hz: float | None = None
    rolling: bool = False

    def params(self, speed_hz: float, r_d_m: float) -> dict:
        """x0_m, y0_m, vx0_m_s, vy0_m_s for a case spinning at ``speed_hz``."""
        omega = 2.0 * math.pi * speed_hz
        if self.rolling:
            psi_dot = -r_d_m * omega / self.radius_m
        elif self.whirl_hz is not None:
            psi_dot = 2.0 * math.pi * self.whirl_hz
        else:
            psi_dot = (self.whirl_ratio or 0.0) * omega
        sin_a, cos_a = same.sincos(math.radians(self.angle_deg))  # the same start on every machine
        r = self.radius_m
        v = psi_dot * r
        return {"x0_m": r * cos_a, "y0_m": r * sin_a, "vx0_m_s": -v * sin_a, "vy0_m_s": v * cos_a}


@dataclass(frozen=True)
class Ensemble:
    """``[ensemble]``: ``replicas`` starts per cell.  Replica 0 is the case as configured; replica
    k >= 1 moves the initial disk-centre position by at most ``perturb_m``, in a direction and
    by a distance drawn from a generator seeded by a hash of the case's parameters and k, so a
    rerun makes the same starts."""

    replicas: int
    perturb_m: float
    key: str = "perturb_mm"  # as written: perturb_mm or perturb_m


@dataclass(frozen=True)
class Grid:
    name: str
    drive: str
    fixed: dict  # user keys -> values, [fixed] merged with [grid.fixed]
    solver: dict  # resolved settings (all names)
    axes: tuple[Axis, ...]

    @property
    def n_cases(self) -> int:
        return math.prod(len(a.values) for a in self.axes)


@dataclass(frozen=True)
class BoundarySpec:
    """The ``[boundary]`` table: search ``key`` over [start, stop] by a coarse scan and bisection."""

    key: str  # as written, e.g. "mu" or "gap_mm"
    field: str
    start: float
    stop: float
    coarse: int
    tolerance: float
    predicate: str
    level: float = 0.5  # p_backward: the probability whose crossing is searched
    valid_only: bool = False  # an invalid case is a value of its own, "invalid", never the predicate's

    @property
    def scan(self) -> np.ndarray:
        return np.linspace(self.start, self.stop, self.coarse)

    @property
    def dense_equivalent(self) -> int:
        """Points of an evenly spaced grid as fine as the tolerance."""
        return int(math.floor((self.stop - self.start) / self.tolerance + 1e-9)) + 1


@dataclass(frozen=True)
class SweepConfig:
    path: str
    text: str
    name: str
    description: str
    block_size: int
    output: str | None
    classify: dict
    grids: tuple[Grid, ...]
    fingerprint: str = field(default="")
    initial: dict = field(default_factory=dict)  # name -> InitialState
    boundary: BoundarySpec | None = None
    hysteresis: tuple[float, ...] | None = None  # the upward speed steps, Hz
    ensemble: Ensemble | None = None
    max_cases: int = DEFAULT_MAX_CASES

    @property
    def n_cases(self) -> int:
        return sum(g.n_cases for g in self.grids)

    @property
    def text_sha256(self) -> str:
        """The SHA-256 of the config's text: the manifest holds the text, each part this hash."""
        return hashlib.sha256(self.text.encode()).hexdigest()


def _fail(path, key, message):
    raise ConfigError(f"{path}: {key}: {message}")


def _table(path, where, value) -> dict:
    """``value`` if it is a TOML table, else a ConfigError naming ``where``."""
    if not isinstance(value, dict):
        _fail(path, where, f"must be a table, got {_show(value)}")
    return value


def _show(value) -> str:
    """A value for an error message, cut short so a hostile one cannot flood the terminal."""
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _check_keys(path, where, table, allowed):
    _table(path, where, table)
    for key in table:
        if key not in allowed:
            close = [k for k in allowed if k.split("_")[0] == key.split("_")[0]]
            hint = f" (known: {', '.join(sorted(allowed))})" if len(allowed) < 15 else ""
            _fail(path, f"{where}.{key}" if where else key, f"unknown key{hint}" + (f"; did you mean {close[0]!r}?" if close else ""))


def _is_number(value) -> bool:
    """A finite int or float (not a bool); an int too large for a float is not finite."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


def _whole(path, key, value, least: int, most: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < least or (most is not None and value > most):
        bound = f">= {least}" + (f" and <= {most:g}" if most is not None else "")
        _fail(path, key, f"must be a whole number {bound}, got {_show(value)}")
    return value


def check_name(path, key, value) -> str:
    """A name that becomes a folder or a file name: plain, printable, not hidden, not too long."""
    if value is None:
        _fail(path, key, "missing: every config needs a name (its results go to results/<name>)")
    if not isinstance(value, str) or not value:
        _fail(path, key, f"must be a non-empty string, got {_show(value)}")
    bad = [c for c in value if c in "/\\" or unicodedata.category(c)[0] in "CZ" and c != " "]
    if bad:
        _fail(path, key, f"must be a plain folder name: no separators, control characters or line breaks, "
                         f"got {_show(value)}")
    if value.startswith(".") or value != value.strip():
        _fail(path, key, f"must not start with '.' or with or end in a space, got {_show(value)}")
    if len(value) > NAME_MAX:
        _fail(path, key, f"must be at most {NAME_MAX} characters, got {len(value)}")
    return value


def _axis_values(path, key, spec, limit: int, field_name: str = "") -> tuple:
    """The values of an axis (a list or a range table), checked: numbers (or enum names),
    finite, distinct (enum names and their codes count as one), at most ``limit``."""
    if isinstance(spec, list):
        return _list_axis(path, key, spec, limit, field_name)
    if isinstance(spec, dict):
        return _range_axis(path, key, spec, limit)
    _fail(path, key, f"an axis is a list of values or a range table {{start, stop, num}}, got {_show(spec)}")


def _list_axis(path, key, spec: list, limit: int, field_name: str) -> tuple:
    """An axis given as its list of values."""
    if not spec:
        _fail(path, key, "an axis needs at least one value, got []")
    if len(spec) > limit:
        _fail(path, key, f"{len(spec)} values, more than max_cases = {limit}")
    for v in spec:
        if isinstance(v, str) and field_name in ENUMS:
            continue
        if not _is_number(v):
            _fail(path, key, f"axis values must be finite numbers{' (or names)' if field_name in ENUMS else ''}, "
                             f"got {_show(v)}")
    same = [float(ENUMS[field_name].get(v, -1)) if isinstance(v, str) else float(v) for v in spec] \
        if field_name in ENUMS else [float(v) for v in spec]
    if len(set(same)) != len(spec):
        _fail(path, key, f"axis values must be distinct, got {_show(spec)}")
    return tuple(spec)


def _range_axis(path, key, spec: dict, limit: int) -> tuple:
    """An axis given as a range table {start, stop, num, scale}."""
    _check_keys(path, key, spec, RANGE_KEYS)
    for k in ("start", "stop", "num"):
        if k not in spec:
            _fail(path, f"{key}.{k}", "missing (a range needs start, stop and num)")
    start, stop = spec["start"], spec["stop"]
    scale = spec.get("scale", "linear")
    for k, v in (("start", start), ("stop", stop)):
        if not _is_number(v):
            _fail(path, f"{key}.{k}", f"must be a finite number, got {_show(v)}")
    num = _whole(path, f"{key}.num", spec["num"], 1, limit)
    if scale not in ("linear", "log"):
        _fail(path, f"{key}.scale", f"must be 'linear' or 'log', got {_show(scale)}")
    if num > 1 and start == stop:
        _fail(path, key, f"an empty range: start = stop = {start!r} with num = {num}")
    if scale == "log":
        if start <= 0 or stop <= 0:
            _fail(path, key, f"a log range needs start and stop > 0, got {start!r}, {stop!r}")
        values = np.array(geomspace(start, stop, num))
    else:
        values = np.linspace(start, stop, num)
    if len(set(values.tolist())) != num:
        _fail(path, key, f"{num} values between {start!r} and {stop!r} are not distinct in float64")
    return tuple(float(v) for v in values)


def _check_params(path, where, params: dict, drive: str):
    try:
        resolve_params({**params, "drive": drive})
    except ValueError as exc:
        _fail(path, where, str(exc))


def _check_fixed(path, drive, layers):
    """Check the fixed parameters of a grid, naming the key at fault (``fixed.k_b`` or
    ``grid[1].fixed.k_b``): keys are added one by one, and the first that makes the set
    invalid is the one named."""
    given = {}
    for where, table in layers:
        for key, value in table.items():
            try:
                canonical_name(key)
            except ValueError as exc:
                _fail(path, f"{where}.{key}", str(exc))
            if canonical_name(key)[0] == "drive":
                _fail(path, f"{where}.drive", "the drive is set per grid: grid.drive")
            given[key] = value
            _check_params(path, f"{where}.{key}", given, drive)
    return given


def _check_classify(path, raw) -> dict:
    _check_keys(path, "classify", raw, set(THRESHOLDS))
    try:
        return check_thresholds(raw)
    except ValueError as exc:
        key = next((k for k in raw if f"{k!r}" in str(exc)), "")
        _fail(path, f"classify.{key}" if key else "classify", str(exc))


def _initial_states(path, raw) -> dict:
    initial = {REST: InitialState(REST)}
    starts = {InitialState(""): REST}
    for iname, spec in _table(path, "initial", raw).items():
        where = f"initial.{iname}"
        check_name(path, where, iname)
        if iname == REST:
            _fail(path, where, "'rest' is built in (the paper's start) and cannot be redefined")
        _check_keys(path, where, spec, INITIAL_KEYS)
        numbers = {}
        for key, value in spec.items():
            if key == "rolling":
                if not isinstance(value, bool):
                    _fail(path, f"{where}.rolling", f"must be true or false, got {_show(value)}")
                continue
            if not _is_number(value):
                _fail(path, f"{where}.{key}", f"must be a finite number, got {_show(value)}")
            numbers[key] = float(value)
        if ("radius_mm" in numbers) == ("radius_m" in numbers):
            _fail(path, where, "give the start radius once, as radius_mm or radius_m")
        radius = numbers.get("radius_m", to_si(numbers.get("radius_mm", 0.0), 1e-3))
        if radius <= 0:
            key = "radius_mm" if "radius_mm" in numbers else "radius_m"
            _fail(path, f"{where}.{key}", f"must be > 0, got {spec[key]!r}")
        speeds = [k for k in ("whirl_ratio", "whirl_hz") if k in numbers] + (["rolling"] if spec.get("rolling") else [])
        if len(speeds) != 1:
            _fail(path, where, f"give exactly one of whirl_ratio, whirl_hz or rolling = true, got {speeds or 'none'}")
        state = InitialState(iname, radius, numbers.get("angle_deg", 0.0), numbers.get("whirl_ratio"),
                             numbers.get("whirl_hz"), bool(spec.get("rolling", False)))
        twin = starts.get(replace(state, name=""))  # by value, so that many states are no quadratic search
        if twin is not None:
            _fail(path, where, f"the same start as {twin!r}: every case would be there twice")
        starts[replace(state, name="")] = iname
        initial[iname] = state
    return initial


def _ensemble(path, raw) -> Ensemble:
    _check_keys(path, "ensemble", raw, ENSEMBLE_KEYS)
    replicas = _whole(path, "ensemble.replicas", raw.get("replicas"), 1, MAX_REPLICAS)
    given = [k for k in ("perturb_mm", "perturb_m") if k in raw]
    if len(given) != 1:
        _fail(path, "ensemble", f"give the perturbation once, as perturb_mm or perturb_m, got {given or 'none'}")
    value = raw[given[0]]
    if not _is_number(value) or not value > 0:
        _fail(path, f"ensemble.{given[0]}", f"must be a finite number > 0, got {_show(value)}")
    return Ensemble(replicas, to_si(float(value), 1e-3 if given[0] == "perturb_mm" else 1.0), given[0])


def _grid(path, i, g, fixed, solver, initial, limit, ensemble=None) -> Grid:
    where = f"grid[{i}]"
    _check_keys(path, where, g, GRID_KEYS)
    gname = check_name(path, f"{where}.name", g.get("name", f"grid{i}"))
    drive = g.get("drive", "constant_speed")
    if not isinstance(drive, str) or drive not in DRIVES:
        _fail(path, f"{where}.drive", f"must be one of {sorted(DRIVES)}, got {_show(drive)}")
    gfixed = _table(path, f"{where}.fixed", g.get("fixed", {}))
    merged_fixed = _check_fixed(path, drive, [("fixed", fixed), (f"{where}.fixed", gfixed)])
    merged_fixed = _with_rig(path, where, drive, merged_fixed, g.get("axes"))
    gsolver = g.get("solver", {})
    resolved_solver = _grid_solver(path, where, drive, solver, gsolver)
    axes_raw = g.get("axes")
    if not isinstance(axes_raw, dict) or not axes_raw:
        _fail(path, f"{where}.axes", f"a grid needs at least one axis (a table of them), got {_show(axes_raw)}")
    axes = _grid_axes(path, where, drive, axes_raw, merged_fixed, initial, limit)
    if ensemble is not None and ensemble.replicas > 1:  # last, so the replicas of a cell lie side by side
        axes.append(Axis(key=REPLICA, field=REPLICA, values=tuple(range(ensemble.replicas))))
    _check_axis_values(path, where, drive, axes, merged_fixed, limit)
    grid = Grid(gname, drive, merged_fixed, resolved_solver, tuple(axes))
    if drive == "motor" and run_up_target_hz(resolved_solver, 1.0):
        _check_grid_target(path, where, grid, gsolver)
    _check_ignored(path, where, grid, axes_raw, gfixed)
    return grid


def _grid_solver(path, where, drive: str, solver: dict, gsolver) -> dict:
    """A grid's run settings, its ``[grid.solver]`` over the config's ``[solver]``, checked; the key
    named is the layer's that set the value at fault."""
    _check_keys(path, f"{where}.solver", gsolver, set(SETTING_NAMES))
    try:
        resolved = resolve_settings({**solver, **gsolver})
    except ValueError as exc:
        message = str(exc)  # the setting it names first is the one at fault
        name = min((k for k in SETTING_NAMES if f"{k!r}" in message), key=lambda k: message.index(f"{k!r}"),
                   default="")
        layer = f"{where}.solver" if name in gsolver or (not name and gsolver) else "solver"
        _fail(path, f"{layer}.{name}" if name else layer, str(exc))
    for target in ("stop_speed_ratio", "stop_speed_hz", "hold_s"):
        if drive != "motor" and resolved[target] > 0:
            layer = f"{where}.solver" if target in gsolver else "solver"
            _fail(path, f"{layer}.{target}", f"the {drive} drive holds its speed_hz; a speed target is for motor "
                                             f"run-ups (drive = \"motor\"), got {resolved[target]!r}")
    return resolved


def _grid_axes(path, where, drive: str, axes_raw: dict, merged_fixed: dict, initial: dict, limit: int) -> list:
    """A grid's axes, each checked on its own and against the grid's fixed parameters."""
    axes = []
    fields_seen = {}
    fixed_fields = {canonical_name(k)[0]: k for k in merged_fixed}
    for key, spec in axes_raw.items():
        akey = f"{where}.axes.{key}"
        if key == "initial":
            _check_initial_axis(path, akey, drive, spec, merged_fixed, initial)
            axes.append(Axis(key=key, field=key, values=tuple(spec)))
            continue
        try:
            fname, _ = canonical_name(key)
        except ValueError as exc:
            _fail(path, akey, str(exc))
        if fname == "drive":
            _fail(path, akey, "the drive is not an axis: use one [[grid]] per drive")
        if fname in fields_seen:
            _fail(path, akey, f"the same parameter as axis {fields_seen[fname]!r}")
        if fname in fixed_fields:
            _fail(path, akey, f"also given as fixed parameter {fixed_fields[fname]!r}; give it once")
        fields_seen[fname] = key
        axes.append(Axis(key=key, field=fname, values=_axis_values(path, akey, spec, limit, fname)))
    return axes


def _check_initial_axis(path, akey, drive: str, spec, merged_fixed: dict, initial: dict) -> None:
    """An ``initial`` axis: distinct names of the config's initial states, each a valid start here."""
    if (not isinstance(spec, list) or not spec or any(not isinstance(v, str) or v not in initial for v in spec)
            or len(set(spec)) != len(spec)):
        _fail(path, akey, f"must be a list of distinct initial-state names from {sorted(initial)}, got {_show(spec)}")
    clash = [k for k in merged_fixed if canonical_name(k)[0] in INITIAL_FIELDS]
    if clash:
        _fail(path, akey, f"sets the initial state, which {clash[0]!r} in fixed also sets")
    if drive == "motor" and any(initial[v].whirl_ratio is not None or initial[v].rolling for v in spec if v != REST):
        _fail(path, akey, "a run-up starts at zero spin, so its initial whirl must be given as whirl_hz")
    for v in spec:
        if v != REST:
            start = initial[v].params(0.0 if drive == "motor" else 1.0, 0.05)
            _check_params(path, f"initial.{v}", {**merged_fixed, "x0_m": start["x0_m"], "y0_m": start["y0_m"]}, drive)


def _check_axis_values(path, where, drive: str, axes: list, merged_fixed: dict, limit: int) -> None:
    """The grid's case count within ``limit``, then each axis value against the fixed parameters."""
    n_cases = math.prod(len(a.values) for a in axes)
    if n_cases > limit:
        _fail(path, where, f"{' x '.join(str(len(a.values)) for a in axes)} = {n_cases:,} cases, more than "
                           f"max_cases = {limit:,}; raise max_cases in the config if you mean it")
    for axis in axes:  # each value against the fixed parameters, once the count is known to be sane
        if axis.field not in ("initial", REPLICA):
            for v in axis.values:
                _check_params(path, f"{where}.axes.{axis.key}", {**merged_fixed, axis.key: v}, drive)


def _check_grid_target(path, where, grid: Grid, gsolver) -> None:
    """A run-up grid's speed target, against the fastest critical speed of its cases."""
    layer_of = {k: f"{where}.solver" if k in gsolver else "solver" for k in ("stop_speed_ratio", "stop_speed_hz")}
    fastest = max(critical_speed_hz({"k_b": k, "m_d": m_d, "m_e": m_e}) for k in _field_values("k_b", grid)
                  for m_d in _field_values("m_d", grid) for m_e in _field_values("m_e", grid))
    try:
        check_run_up_target(grid.solver, fastest)
    except ValueError as exc:
        key = "stop_speed_hz" if grid.solver["stop_speed_hz"] else "stop_speed_ratio"
        _fail(path, f"{layer_of[key]}.{key}", str(exc))


def _check_ignored(path, where, grid: Grid, axes_raw: dict, gfixed: dict) -> None:
    """No axis that some of the grid's cases ignore, and no fixed key that all of them do."""
    ignored_somewhere, ignored_everywhere = grid_ignored(grid.drive, grid.fixed, list(grid.axes))
    for axis in grid.axes:
        if axis.field in ignored_somewhere:
            _fail(path, f"{where}.axes.{axis.key}", f"{ignored_somewhere[axis.field]} ignores {axis.key!r}, so this axis "
                  f"would repeat the same case (give a [[grid]] of its own to what reads it); got {_show(axes_raw[axis.key])}")
    for key in gfixed:
        fname = canonical_name(key)[0]
        if fname in ignored_everywhere:
            _fail(path, f"{where}.fixed.{key}", f"{ignored_everywhere[fname]} ignores {key!r} in every case of this grid, "
                                                f"so it would change nothing: leave it out")


def _with_rig(path, where, drive: str, fixed: dict, axes_raw) -> dict:
    """A grid's fixed parameters with its ``rig`` (``engine.rig``, ``engine.cases.rig_parameters``) written
    out: the rig's parameters under those the grid gives by name, fixed or as axes, without the ones no
    case of the grid reads; ``rig`` and ``ring_width_mm`` themselves are gone.  The rig is one per grid, so
    neither is an axis, and its ring is its own."""
    axes_raw = axes_raw if isinstance(axes_raw, dict) else {}
    axis_fields = {}
    for key in axes_raw:
        try:
            axis_fields[canonical_name(key)[0]] = key
        except ValueError:
            continue  # named at fault by the axes' own check
    for name in RIG_KEYS:
        if name in axis_fields:
            _fail(path, f"{where}.axes.{axis_fields[name]}", "a rig is one per grid: give it in fixed (one [[grid]] "
                                                              "per rig or ring width)")
    keys = {canonical_name(k)[0]: k for k in fixed}
    if "rig" not in keys:
        return fixed
    if "ring" in axis_fields:  # a fixed ring beside the rig is refused where the fixed values are checked
        _fail(path, f"{where}.axes.{axis_fields['ring']}", "the rig's ring is its own (flexible, on its support: "
                                                            "engine.rig); a grid of another ring takes no rig")
    rig = rig_parameters({name: to_si(float(fixed[keys[name]]), canonical_name(keys[name])[1])
                          if name == "ring_width_m" else fixed[keys[name]] for name in RIG_KEYS if name in keys})
    given = {k: v for k, v in fixed.items() if canonical_name(k)[0] not in RIG_KEYS}
    taken = set(keys) | set(axis_fields)
    added = {name: value for name, value in rig.items() if name not in taken}
    _, everywhere = grid_ignored(drive, {**given, **added}, [])
    return {**{name: value for name, value in added.items() if name not in everywhere}, **given}


def _field_values(name: str, grid: Grid, boundary: BoundarySpec | None = None) -> list[float]:
    """Every value (SI) a grid's cases give parameter ``name``: its axis, its fixed value, or the default."""
    for axis in grid.axes:
        if axis.field == name:
            return [to_si(float(v), canonical_name(axis.key)[1]) for v in axis.values]
    if boundary is not None and boundary.field == name:
        factor = canonical_name(boundary.key)[1]
        return [to_si(boundary.start, factor), to_si(boundary.stop, factor)]
    for key, value in grid.fixed.items():
        if canonical_name(key)[0] == name:
            return [to_si(float(value), canonical_name(key)[1])]
    return [DEFAULTS[name]]


def _check_ensemble(path, ensemble: Ensemble, grids, boundary, initial) -> None:
    """Every replica's start obeys the rules an initial state's does: a perturbation of at most the
    gap (so no replica starts deep in the ring), and every start inside the divergence radius."""
    key = f"ensemble.{ensemble.key}"
    for grid in grids:
        gap = min(_field_values("gap_m", grid, boundary))
        if ensemble.perturb_m > gap:
            _fail(path, key, f"a perturbation of {ensemble.perturb_m * 1e3:g} mm is more than the radial gap "
                             f"({gap * 1e3:g} mm in grid {grid.name!r}): replicas would start inside the ring; give at "
                             f"most the gap")
        starts = [s for a in grid.axes if a.field == "initial" for s in a.values] or [REST]
        radius = max(initial[s].radius_m if s != REST else math.hypot(max(map(abs, _field_values("x0_m", grid))),
                                                                       max(map(abs, _field_values("y0_m", grid))))
                     for s in starts)
        diverge = min(_field_values("diverge_radius_m", grid, boundary))
        if not radius + ensemble.perturb_m < diverge:
            _fail(path, key, f"a start {radius * 1e3:g} mm from the centre, moved by up to {ensemble.perturb_m * 1e3:g} "
                             f"mm, reaches diverge_radius_m ({diverge * 1e3:g} mm in grid {grid.name!r}): a replica "
                             f"would end before it starts")


def _code(name: str, value) -> float:
    return float(ENUMS[name][value]) if isinstance(value, str) else float(value)


def _grid_choices(drive: str, fixed: dict, axes) -> dict[str, list[float]]:
    """The codes each structural choice (``engine.cases.STRUCTURAL``) takes in a grid's cases: its
    axis values, its fixed value, or the default."""
    choices = {name: [DEFAULTS[name]] for name in STRUCTURAL}
    choices["drive"] = [float(DRIVES[drive])]
    for key, value in fixed.items():
        name = canonical_name(key)[0]
        if name in choices:
            choices[name] = [_code(name, value)]
    for axis in axes:
        if axis.field in choices:
            choices[axis.field] = [_code(axis.field, v) for v in axis.values]
    return choices


def grid_ignored(drive: str, fixed: dict, axes) -> tuple[dict, dict]:
    """The parameters some case of a grid never reads, and those none of its cases reads (each
    with the choice that makes it so: ``engine.cases.ignored_parameters``), over every
    combination of its structural choices (drive, ring, contact model and law, friction)."""
    choices = _grid_choices(drive, fixed, axes)
    somewhere: dict[str, str] = {}
    everywhere: dict[str, str] | None = None
    for combination in itertools.product(*choices.values()):
        ignored = ignored_parameters(dict(zip(choices, combination)))
        for name, why in ignored.items():
            somewhere.setdefault(name, why)
        everywhere = dict(ignored) if everywhere is None else {k: v for k, v in everywhere.items() if k in ignored}
    return somewhere, everywhere or {}


def _rings_of(grid) -> set:
    return set(_grid_choices(grid.drive, grid.fixed, grid.axes)["ring"])


def _boundary(path, raw, grids, ensemble=None) -> BoundarySpec:
    _check_keys(path, "boundary", raw, BOUNDARY_KEYS)
    if len(grids) != 1:
        _fail(path, "grid", "a boundary search takes exactly one [[grid]] (its axes are the outer axes)")
    grid = grids[0]
    key, fname = _boundary_axis(path, raw, grid)
    start, stop, coarse, tolerance = _boundary_range(path, raw)
    predicate, level = _boundary_predicate(path, raw, grid, ensemble)
    valid_only = raw.get("valid_only", False)
    if not isinstance(valid_only, bool):
        _fail(path, "boundary.valid_only", f"must be true or false, got {_show(valid_only)}")
    for v in (start, stop):
        _check_params(path, "boundary", {**grid.fixed, key: v}, grid.drive)
    return BoundarySpec(key, fname, start, stop, coarse, tolerance, predicate, float(level), valid_only)


def _boundary_axis(path, raw, grid: Grid) -> tuple[str, str]:
    """The parameter the search bisects along (its key and field): one the grid's cases read, that
    takes a range and is neither an axis nor fixed."""
    key = raw.get("axis", "mu")
    if not isinstance(key, str):
        _fail(path, "boundary.axis", f"must be a parameter name, got {_show(key)}")
    try:
        fname, _ = canonical_name(key)
    except ValueError as exc:
        _fail(path, "boundary.axis", str(exc))
    if fname in ENUMS or fname == "ring":
        _fail(path, "boundary.axis", f"{key!r} takes a few set values, not a range to bisect")
    ignored, _ = grid_ignored(grid.drive, grid.fixed, grid.axes)
    if fname in ignored:
        _fail(path, "boundary.axis", f"{ignored[fname]} ignores {key!r}: the predicate could not change along it")
    if _rings_of(grid) == {float(RING_NONE)}:
        _fail(path, "boundary", "ring = 'none' has no contact at all, so no predicate can change: the search could "
                                "never cross")
    taken = {a.field for a in grid.axes} | {canonical_name(k)[0] for k in grid.fixed}
    if fname in taken:
        _fail(path, "boundary.axis", f"{key!r} is also a grid axis or fixed parameter; give it once")
    return key, fname


def _boundary_range(path, raw) -> tuple[float, float, int, float]:
    """(start, stop, coarse, tolerance) of the search, the tolerance between float64's halving and
    the coarse step."""
    values = {}
    for name in ("start", "stop", "tolerance"):
        v = raw.get(name)
        if not _is_number(v):
            _fail(path, f"boundary.{name}", f"must be a finite number, got {_show(v)}")
        values[name] = float(v)
    coarse = _whole(path, "boundary.coarse", raw.get("coarse", 9), 2, 10_000)
    start, stop, tolerance = values["start"], values["stop"], values["tolerance"]
    if not stop > start:
        _fail(path, "boundary", f"stop must exceed start, got {start!r} and {stop!r}")
    step = (stop - start) / (coarse - 1)
    floor = BOUNDARY_TOLERANCE_FLOOR * max(stop - start, abs(start), abs(stop))
    if not floor <= tolerance < step:
        _fail(path, "boundary.tolerance", f"must be at least {floor:g} (float64 halving) and below the coarse step "
                                          f"{step:g}, got {tolerance!r}")
    return start, stop, coarse, tolerance


def _boundary_predicate(path, raw, grid: Grid, ensemble) -> tuple[str, float]:
    """(predicate, level): what the search bisects on, and for ``p_backward`` the probability level."""
    predicate = raw.get("predicate", "backward")
    if predicate not in PREDICATES:
        _fail(path, "boundary.predicate", f"must be one of {list(PREDICATES)}, got {_show(predicate)}")
    level = raw.get("level", 0.5)
    if predicate != "p_backward" and "level" in raw:
        _fail(path, "boundary.level", "a probability level is for predicate = \"p_backward\"")
    if not _is_number(level) or not 0 < level < 1:
        _fail(path, "boundary.level", f"must be a probability in (0, 1), got {_show(level)}")
    if predicate == "p_backward" and grid.drive == "motor" and run_up_target_hz(grid.solver, 1.0):
        _fail(path, "boundary.predicate", "p_backward bisects on the share of replicas switched by the end, and run-ups "
                                          "that stop on their speed target end at different times, where that share is "
                                          "biased: run the ensemble as a sweep (its maps use Kaplan-Meier)")
    if predicate == "p_backward" and (ensemble is None or ensemble.replicas < 2):
        _fail(path, "boundary.predicate", "p_backward is a probability over starts: it needs an [ensemble] table "
                                          "with replicas >= 2")
    return predicate, level


def _hysteresis(path, raw, grids, limit) -> tuple[float, ...]:
    _check_keys(path, "hysteresis", raw, {"speed_hz"})
    if "speed_hz" not in raw:
        _fail(path, "hysteresis.speed_hz", "missing: the speed steps (a list or a range)")
    if len(grids) != 1 or grids[0].drive != "constant_speed":
        _fail(path, "grid", "a hysteresis run takes exactly one constant_speed [[grid]]")
    grid = grids[0]
    if any(a.field == "speed_hz" for a in grid.axes) or "speed_hz" in grid.fixed:
        _fail(path, "grid", "speed_hz is the hysteresis axis; remove it from the grid")
    if grid.solver["settle_stop"]:
        _fail(path, "solver.settle_stop", "a hysteresis step hands its end state on at t_end_s, so it cannot stop early")
    moving = [stator_of(code).NAME for code in sorted(_rings_of(grid)) if stator_of(code).STATE]
    if moving:
        where = next((f"grid[0].axes.{a.key}" for a in grid.axes if a.field == "ring"), "ring")
        _fail(path, where, "a hysteresis chain starts each case from the previous one's end state, and a moving "
                           "stator's own state has no initial-state parameters to carry it: got ring = "
                           f"\"{moving[0]}\"; use \"fixed\"")
    speeds = sorted(float(v) for v in _axis_values(path, "hysteresis.speed_hz", raw["speed_hz"], limit, "speed_hz"))
    if len(speeds) < 2 or speeds[0] <= 0:
        _fail(path, "hysteresis.speed_hz", f"needs at least two speeds > 0, got {speeds!r}")
    if grid.n_cases * 2 * len(speeds) > limit:
        _fail(path, "hysteresis.speed_hz", f"{grid.n_cases * 2 * len(speeds):,} cases, more than max_cases = {limit:,}")
    return tuple(speeds)


def load_config(path: str | Path) -> SweepConfig:
    """Read and validate a sweep config.

    Raises
    ------
    ConfigError
        On any problem, with the file, the key and the value in the message; also for a
        file that is a folder, unreadable or not UTF-8 text.
    FileNotFoundError
        If there is no such file.
    """
    path = Path(path)
    try:
        data = _read_bounded(path)
    except IsADirectoryError:
        raise ConfigError(f"{path}: a folder, not a config file") from None
    except FileNotFoundError:
        raise
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read it ({exc.strerror or exc})") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not UTF-8 text (byte {exc.start}): a config is a TOML text file") from None
    return parse_config(text, path)


def _read_bounded(path: Path) -> bytes:
    """The bytes of a config file, refusing anything but a regular file (a FIFO or a device would
    block or never end) and more than ``CONFIG_MAX_BYTES``."""
    import os
    import stat

    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    try:
        st = os.fstat(fd)
        if stat.S_ISDIR(st.st_mode):
            raise IsADirectoryError(path)
        if not stat.S_ISREG(st.st_mode):
            raise ConfigError(f"{path}: not a regular file: a config is a TOML text file")
        data = os.read(fd, CONFIG_MAX_BYTES + 1)
        while len(data) <= CONFIG_MAX_BYTES and (more := os.read(fd, CONFIG_MAX_BYTES + 1 - len(data))):
            data += more
    finally:
        os.close(fd)
    if len(data) > CONFIG_MAX_BYTES:
        raise ConfigError(f"{path}: larger than {CONFIG_MAX_BYTES:,} bytes: a config is a few kB of TOML (give long "
                          f"axes as ranges)")
    return data


def _check_strings(path, raw, where="") -> None:
    """Every string value (and table key) at most ``STRING_MAX`` characters, naming the key."""
    items = raw.items() if isinstance(raw, dict) else enumerate(raw)
    for key, value in items:
        here = f"{where}.{key}" if where and isinstance(raw, dict) else f"{where}[{key}]" if where else str(key)
        if isinstance(key, str) and len(key) > STRING_MAX:
            _fail(path, _show(key), f"a key of {len(key):,} characters, more than {STRING_MAX:,}")
        if isinstance(value, str) and len(value) > STRING_MAX:
            _fail(path, here, f"{len(value):,} characters, more than {STRING_MAX:,}")
        if isinstance(value, (dict, list)):
            _check_strings(path, value, here)


def _grids(path, grids_raw, fixed, solver, initial, limit, ensemble) -> list:
    """The config's ``[[grid]]`` tables, each checked, their names unique and their cases within ``limit``."""
    if not isinstance(grids_raw, list) or not grids_raw:
        _fail(path, "grid", f"at least one [[grid]] table is needed, got {_show(grids_raw)}")
    grids, seen, total = [], set(), 0
    for i, g in enumerate(grids_raw):
        grid = _grid(path, i, _table(path, f"grid[{i}]", g), fixed, solver, initial, limit, ensemble)
        if grid.name in seen:
            _fail(path, f"grid[{i}].name", f"must be unique, got {grid.name!r} twice")
        seen.add(grid.name)
        total += grid.n_cases
        if total > limit:
            _fail(path, "grid", f"{total:,} cases in all, more than max_cases = {limit:,}; raise max_cases in the "
                                f"config if you mean it")
        grids.append(grid)
    return grids


def _check_grids_stop(path, grids: list, grids_raw: list, classify: dict) -> None:
    """Each grid's ``stop_beyond_model_s`` where its cases have a frequency range to stop beyond."""
    for i, grid in enumerate(grids):
        try:
            refuse_stop_without_range(grid.solver, _rings_of(grid), classify)
        except ValueError as exc:
            key = "classify.model_max_hz" if "threshold" in str(exc) else (
                f"grid[{i}].solver.stop_beyond_model_s" if "stop_beyond_model_s" in grids_raw[i].get("solver", {})
                else "solver.stop_beyond_model_s")
            _fail(path, key, str(exc))


def _check_shared_fixed(path, fixed: dict, grids: list) -> None:
    """A ``[fixed]`` key, shared by the grids, is refused only where no grid reads it."""
    everywhere = [grid_ignored(g.drive, g.fixed, g.axes)[1] for g in grids]
    for key in fixed:
        whys = [ignored.get(canonical_name(key)[0]) for ignored in everywhere]
        if all(whys):
            _fail(path, f"fixed.{key}", f"{whys[0]} ignores {key!r} in every case of every grid, so it would change "
                                        f"nothing: leave it out")


def _check_run_kind(path, ensemble, boundary, hysteresis) -> None:
    """A config is a sweep, a boundary search or a hysteresis run; replicas only where they mean something."""
    if boundary is not None and hysteresis is not None:
        _fail(path, "hysteresis", "a config has a [boundary] or a [hysteresis] table, not both")
    if ensemble is not None and (hysteresis is not None or (boundary is not None and boundary.predicate != "p_backward")):
        _fail(path, "ensemble", "replicas are for sweeps, and for a boundary search with predicate = \"p_backward\": "
                                "a hysteresis run or another boundary takes one start per point")


def parse_config(text: str, path: str | Path = "<config>") -> SweepConfig:
    """Validate a config given as text; ``path`` names it in error messages."""
    if len(text.encode()) > CONFIG_MAX_BYTES:  # before the parser spends its time on it
        raise ConfigError(f"{path}: larger than {CONFIG_MAX_BYTES:,} bytes: a config is a few kB of TOML")
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    except RecursionError:
        raise ConfigError(f"{path}: not valid TOML: nested too deeply") from None
    _check_strings(path, raw)
    _check_keys(path, "", raw, TOP_KEYS)
    name = check_name(path, "name", raw.get("name"))
    description = raw.get("description", "")
    if not isinstance(description, str):
        _fail(path, "description", f"must be a string, got {_show(description)}")
    block_size = _whole(path, "block_size", raw.get("block_size", DEFAULT_BLOCK_SIZE), 1)
    limit = _whole(path, "max_cases", raw.get("max_cases", DEFAULT_MAX_CASES), 1)
    output = raw.get("output")
    if output is not None and (not isinstance(output, str) or not output or "\0" in output):
        _fail(path, "output", f"must be a folder path, got {_show(output)}")

    fixed = _table(path, "fixed", raw.get("fixed", {}))
    solver = raw.get("solver", {})
    _check_keys(path, "solver", solver, set(SETTING_NAMES))
    classify = _check_classify(path, raw.get("classify", {}))
    initial = _initial_states(path, raw.get("initial", {}))
    ensemble = _ensemble(path, raw["ensemble"]) if "ensemble" in raw else None

    # A boundary search runs its replicas per point itself: they are no outer axis.
    grids = _grids(path, raw.get("grid"), fixed, solver, initial, limit, None if "boundary" in raw else ensemble)
    _check_grids_stop(path, grids, raw["grid"], classify)
    _check_shared_fixed(path, fixed, grids)
    boundary = _boundary(path, raw["boundary"], grids, ensemble) if "boundary" in raw else None
    hysteresis = _hysteresis(path, raw["hysteresis"], grids, limit) if "hysteresis" in raw else None
    _check_run_kind(path, ensemble, boundary, hysteresis)
    if ensemble is not None:
        _check_ensemble(path, ensemble, grids, boundary, initial)
    canonical = json.dumps(raw, sort_keys=True, default=str)
    fingerprint = hashlib.sha256(canonical.encode()).hexdigest()[:16]
    return SweepConfig(
        path=str(path), text=text, name=name, description=description, block_size=block_size,
        output=output, classify=classify, grids=tuple(grids), fingerprint=fingerprint, initial=initial,
        boundary=boundary, hysteresis=hysteresis, ensemble=ensemble, max_cases=limit,
    )


def resolve_config_path(name: str | Path, sweeps_dir: str | Path = "sweeps") -> Path:
    """A bare name (no directory part) is looked up in ``sweeps/``; ``.toml`` may be left off."""
    path = Path(name)
    if path.exists():
        return path
    candidates = []
    if len(path.parts) == 1:
        candidates = [Path(sweeps_dir) / path, Path(sweeps_dir) / (path.name + ".toml")]
    candidates.append(path.with_suffix(".toml") if path.suffix != ".toml" else path)
    for candidate in candidates:
        if candidate.exists():
            return candidate
    raise FileNotFoundError(f"no sweep config {str(name)!r} (looked in: {', '.join(str(c) for c in [path, *candidates])})")

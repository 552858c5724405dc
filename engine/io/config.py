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
    drive = "constant_speed"          # or "motor" (run-up from rest)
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
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..cases import canonical_name, resolve_params, resolve_settings
from ..integrator.settings import SETTING_NAMES
from ..metrics.classify import THRESHOLDS
from ..model.params import DRIVES, ENUMS

TOP_KEYS = {"name", "description", "block_size", "output", "fixed", "solver", "classify", "grid", "initial",
            "boundary", "hysteresis"}
INITIAL_KEYS = {"radius_mm", "radius_m", "angle_deg", "whirl_ratio", "whirl_hz", "rolling"}
INITIAL_FIELDS = ("x0_m", "y0_m", "vx0_m_s", "vy0_m_s", "theta0_rad", "phi0_rad", "phidot0_rad_s")
REST = "rest"
GRID_KEYS = {"name", "drive", "fixed", "solver", "axes"}
RANGE_KEYS = {"start", "stop", "num", "scale"}

#: Parameters that a drive mode never reads: an axis over one of them is a mistake.
IGNORED_BY_DRIVE = {
    "motor": {"speed_hz"},
    "constant_speed": {"torque_scale", "J_m"},
}
DEFAULT_BLOCK_SIZE = 128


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
        a = math.radians(self.angle_deg)
        r = self.radius_m
        v = psi_dot * r
        return {"x0_m": r * math.cos(a), "y0_m": r * math.sin(a), "vx0_m_s": -v * math.sin(a), "vy0_m_s": v * math.cos(a)}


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
    boundary: dict | None = None
    hysteresis: dict | None = None

    @property
    def n_cases(self) -> int:
        return sum(g.n_cases for g in self.grids)


def _fail(path, key, message):
    raise ConfigError(f"{path}: {key}: {message}")


def _check_keys(path, where, table, allowed):
    if not isinstance(table, dict):
        _fail(path, where, f"must be a table, got {table!r}")
    for key in table:
        if key not in allowed:
            close = [k for k in allowed if k.split("_")[0] == key.split("_")[0]]
            hint = f" (known: {', '.join(sorted(allowed))})" if len(allowed) < 15 else ""
            _fail(path, f"{where}.{key}" if where else key, f"unknown key{hint}" + (f"; did you mean {close[0]!r}?" if close else ""))


def _axis_values(path, key, spec) -> tuple:
    if isinstance(spec, list):
        if not spec:
            _fail(path, key, "an axis needs at least one value, got []")
        for v in spec:
            if isinstance(v, bool) or not isinstance(v, (int, float, str)):
                _fail(path, key, f"axis values must be numbers (or names), got {v!r}")
            if isinstance(v, float) and not math.isfinite(v):
                _fail(path, key, f"axis values must be finite, got {v!r}")
        if len(set(spec)) != len(spec):
            _fail(path, key, f"axis values must be distinct, got {spec!r}")
        return tuple(spec)
    if isinstance(spec, dict):
        _check_keys(path, key, spec, RANGE_KEYS)
        for k in ("start", "stop", "num"):
            if k not in spec:
                _fail(path, f"{key}.{k}", "missing (a range needs start, stop and num)")
        start, stop, num = spec["start"], spec["stop"], spec["num"]
        scale = spec.get("scale", "linear")
        for k, v in (("start", start), ("stop", stop)):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                _fail(path, f"{key}.{k}", f"must be a finite number, got {v!r}")
        if isinstance(num, bool) or not isinstance(num, int) or num < 1:
            _fail(path, f"{key}.num", f"must be a whole number >= 1, got {num!r}")
        if scale not in ("linear", "log"):
            _fail(path, f"{key}.scale", f"must be 'linear' or 'log', got {scale!r}")
        if num > 1 and start == stop:
            _fail(path, key, f"an empty range: start = stop = {start!r} with num = {num}")
        if scale == "log":
            if start <= 0 or stop <= 0:
                _fail(path, key, f"a log range needs start and stop > 0, got {start!r}, {stop!r}")
            values = np.geomspace(start, stop, num)
        else:
            values = np.linspace(start, stop, num)
        return tuple(float(v) for v in values)
    _fail(path, key, f"an axis is a list of values or a range table {{start, stop, num}}, got {spec!r}")


def _check_params(path, where, params: dict, drive: str):
    try:
        resolve_params({**params, "drive": drive})
    except ValueError as exc:
        _fail(path, where, str(exc))


def load_config(path: str | Path) -> SweepConfig:
    """Read and validate a sweep config.

    Raises
    ------
    ConfigError
        On any problem, with the file, the key and the value in the message.
    FileNotFoundError
        If there is no such file.
    """
    path = Path(path)
    return parse_config(path.read_text(), path)


def parse_config(text: str, path: str | Path = "<config>") -> SweepConfig:
    """Validate a config given as text; ``path`` names it in error messages."""
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    _check_keys(path, "", raw, TOP_KEYS)
    name = raw.get("name")
    if not isinstance(name, str) or not name.strip() or "/" in name:
        _fail(path, "name", f"must be a non-empty string without '/', got {name!r}")
    description = raw.get("description", "")
    if not isinstance(description, str):
        _fail(path, "description", f"must be a string, got {description!r}")
    block_size = raw.get("block_size", DEFAULT_BLOCK_SIZE)
    if isinstance(block_size, bool) or not isinstance(block_size, int) or block_size < 1:
        _fail(path, "block_size", f"must be a whole number >= 1, got {block_size!r}")
    output = raw.get("output")
    if output is not None and not isinstance(output, str):
        _fail(path, "output", f"must be a path string, got {output!r}")

    fixed = raw.get("fixed", {})
    _check_keys(path, "fixed", fixed, set(fixed))  # is a table
    for key in fixed:
        try:
            canonical_name(key)
        except ValueError as exc:
            _fail(path, f"fixed.{key}", str(exc))
        if key == "drive":
            _fail(path, "fixed.drive", "the drive is set per grid: grid.drive")
    solver = raw.get("solver", {})
    _check_keys(path, "solver", solver, set(SETTING_NAMES))
    classify = raw.get("classify", {})
    _check_keys(path, "classify", classify, set(THRESHOLDS))
    for key, value in classify.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            _fail(path, f"classify.{key}", f"must be a finite number, got {value!r}")

    initial = {REST: InitialState(REST)}
    initial_raw = raw.get("initial", {})
    _check_keys(path, "initial", initial_raw, set(initial_raw))
    for iname, spec in initial_raw.items():
        where = f"initial.{iname}"
        if iname == REST:
            _fail(path, where, "'rest' is built in (the paper's start) and cannot be redefined")
        _check_keys(path, where, spec, INITIAL_KEYS)
        numbers = {}
        for key, value in spec.items():
            if key == "rolling":
                if not isinstance(value, bool):
                    _fail(path, f"{where}.rolling", f"must be true or false, got {value!r}")
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                _fail(path, f"{where}.{key}", f"must be a finite number, got {value!r}")
            numbers[key] = float(value)
        if ("radius_mm" in numbers) == ("radius_m" in numbers):
            _fail(path, where, "give the start radius once, as radius_mm or radius_m")
        radius = numbers.get("radius_m", numbers.get("radius_mm", 0.0) * 1e-3)
        if radius <= 0:
            _fail(path, f"{where}.radius_mm" if "radius_mm" in numbers else f"{where}.radius_m", f"must be > 0, got {radius!r}")
        speeds = [k for k in ("whirl_ratio", "whirl_hz") if k in numbers] + (["rolling"] if spec.get("rolling") else [])
        if len(speeds) != 1:
            _fail(path, where, f"give exactly one of whirl_ratio, whirl_hz or rolling = true, got {speeds or 'none'}")
        initial[iname] = InitialState(iname, radius, numbers.get("angle_deg", 0.0), numbers.get("whirl_ratio"),
                                      numbers.get("whirl_hz"), bool(spec.get("rolling", False)))

    grids_raw = raw.get("grid")
    if not isinstance(grids_raw, list) or not grids_raw:
        _fail(path, "grid", "at least one [[grid]] table is needed")
    grids = []
    seen = set()
    for i, g in enumerate(grids_raw):
        where = f"grid[{i}]"
        _check_keys(path, where, g, GRID_KEYS)
        gname = g.get("name", f"grid{i}")
        if not isinstance(gname, str) or not gname or gname in seen:
            _fail(path, f"{where}.name", f"must be a unique non-empty string, got {gname!r}")
        seen.add(gname)
        drive = g.get("drive", "constant_speed")
        if drive not in DRIVES:
            _fail(path, f"{where}.drive", f"must be one of {sorted(DRIVES)}, got {drive!r}")
        gfixed = g.get("fixed", {})
        _check_keys(path, f"{where}.fixed", gfixed, set(gfixed))
        merged_fixed = dict(fixed)
        for key, value in gfixed.items():
            try:
                canonical_name(key)
            except ValueError as exc:
                _fail(path, f"{where}.fixed.{key}", str(exc))
            merged_fixed[key] = value
        gsolver = g.get("solver", {})
        _check_keys(path, f"{where}.solver", gsolver, set(SETTING_NAMES))
        merged_solver = {**solver, **gsolver}
        try:
            resolved_solver = resolve_settings(merged_solver)
        except ValueError as exc:
            _fail(path, f"{where}.solver" if gsolver else "solver", str(exc))
        axes_raw = g.get("axes")
        if not isinstance(axes_raw, dict) or not axes_raw:
            _fail(path, f"{where}.axes", "a grid needs at least one axis")
        axes = []
        fields_seen = {}
        fixed_fields = {canonical_name(k)[0]: k for k in merged_fixed}
        for key, spec in axes_raw.items():
            akey = f"{where}.axes.{key}"
            if key == "initial":
                if not isinstance(spec, list) or not spec or any(v not in initial for v in spec) or len(set(spec)) != len(spec):
                    _fail(path, akey, f"must be a list of distinct initial-state names from {sorted(initial)}, got {spec!r}")
                clash = [k for k in merged_fixed if canonical_name(k)[0] in INITIAL_FIELDS]
                if clash:
                    _fail(path, akey, f"sets the initial state, which {clash[0]!r} in fixed also sets")
                if drive == "motor" and any(initial[v].whirl_ratio is not None or initial[v].rolling for v in spec if v != REST):
                    _fail(path, akey, "a run-up starts at zero spin, so its initial whirl must be given as whirl_hz")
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
            if fname in IGNORED_BY_DRIVE[drive]:
                _fail(path, akey, f"the {drive!r} drive ignores {key!r}, so this axis would repeat the same case; "
                      f"got {spec!r}")
            fields_seen[fname] = key
            values = _axis_values(path, akey, spec)
            if fname not in ENUMS and any(isinstance(v, str) for v in values):
                _fail(path, akey, f"axis values must be numbers, got {list(values)!r}")
            for v in values:
                _check_params(path, akey, {**merged_fixed, key: v}, drive)
            axes.append(Axis(key=key, field=fname, values=values))
        _check_params(path, f"{where}.fixed", merged_fixed, drive)
        grids.append(Grid(gname, drive, merged_fixed, resolved_solver, tuple(axes)))
    canonical = json.dumps(raw, sort_keys=True, default=str)
    fingerprint = hashlib.sha256(canonical.encode()).hexdigest()[:16]
    return SweepConfig(
        path=str(path), text=text, name=name, description=description, block_size=block_size,
        output=output, classify=dict(classify), grids=tuple(grids), fingerprint=fingerprint, initial=initial,
        boundary=raw.get("boundary"), hysteresis=raw.get("hysteresis"),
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

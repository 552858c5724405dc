"""A sweep config's cases, ids and blocks, expanded lazily.

A case is one row of a ``(n_cases, N_PARAMS)`` parameter block plus the settings vector of
its sub-grid.  Its id is a hash of both, so the same physics under the same solver settings
has the same id in any sweep.  Blocks never cross sub-grids (they share one settings vector)
and depend only on the config, never on the worker count, so a rerun finds the same blocks.

Nothing here holds all cases at once: a block's rows are made from the axes when asked
for, so the memory a sweep needs does not grow with its number of cases.
"""
from __future__ import annotations

import functools
import hashlib
from dataclasses import dataclass

import numpy as np

from ..cases import param_vector, resolve_params, settings_vector
from ..io.config import REPLICA, REST, ConfigError, SweepConfig
from ..model.rotor import P_CONTACT_LAW, P_RING, P_X0_M, P_Y0_M
from ..model.same_math import same


@dataclass(frozen=True)
class Block:
    index: int
    grid: int  # index into config.grids
    start: int  # rows [start, stop) of the whole sweep
    stop: int
    offset: int  # row of the grid at which the block starts

    @property
    def n_cases(self) -> int:
        return self.stop - self.start


def perturbation(p: np.ndarray, replica: int, size_m: float) -> np.ndarray:
    """A start offset (dx, dy) in m, uniform over the disk of radius ``size_m``, the same for
    the same parameters and replica in any run."""
    seed = hashlib.sha256(np.ascontiguousarray(p, dtype="<f8").tobytes() + replica.to_bytes(4, "little")).digest()
    rng = np.random.default_rng(int.from_bytes(seed[:8], "little"))
    angle, share = rng.random(2)
    radius = size_m * np.sqrt(share)
    sin_a, cos_a = same.sincos(2.0 * np.pi * float(angle))  # the same replica on every machine
    return radius * np.array([cos_a, sin_a])


def case_id(p: np.ndarray, s: np.ndarray) -> str:
    """Stable id of one case: a hash of its parameter and settings vectors (float64 bytes)."""
    digest = hashlib.sha256()
    digest.update(np.ascontiguousarray(p, dtype="<f8").tobytes())
    digest.update(np.ascontiguousarray(s, dtype="<f8").tobytes())
    return digest.hexdigest()[:16]


def block_digest(case_ids) -> str:
    """A part is valid only for this exact list of cases."""
    return hashlib.sha256("".join(case_ids).encode()).hexdigest()[:16]


class Plan:
    """The blocks of a sweep, and the cases of any block on demand."""

    def __init__(self, config: SweepConfig):
        self.config = config
        self.settings = [settings_vector(g.solver) for g in config.grids]
        self.n_cases = sum(grid.n_cases for grid in config.grids)

    @functools.cached_property
    def blocks(self) -> tuple[Block, ...]:
        """Every block, in order.  Made on first use: a worker's plan, which makes one block's
        cases, never lists the sweep's thousands of blocks."""
        blocks = []
        start = 0
        for gi, grid in enumerate(self.config.grids):
            for offset in range(0, grid.n_cases, self.config.block_size):
                n = min(self.config.block_size, grid.n_cases - offset)
                blocks.append(Block(len(blocks), gi, start + offset, start + offset + n, offset))
            start += grid.n_cases
        return tuple(blocks)

    def grid_cases(self, gi: int, rows: range) -> list[dict]:
        """Parameters (user keys) of rows ``rows`` of grid ``gi``; the last axis varies fastest.

        An ``initial`` axis value stays in the dict as the state's name; ``resolve_case``
        turns it into the initial position and velocity.
        """
        grid = self.config.grids[gi]
        shape = [len(a.values) for a in grid.axes]
        index = np.unravel_index(np.arange(rows.start, rows.stop), shape)
        common = {**grid.fixed, "drive": grid.drive}
        values = [[a.values[i] for i in column] for a, column in zip(grid.axes, index)]
        keys = [a.key for a in grid.axes]
        return [{**common, **dict(zip(keys, combination))} for combination in zip(*values)]

    def grid_case(self, gi: int, row: int) -> dict:
        """Parameters (user keys) of row ``row`` of grid ``gi`` (``grid_cases``)."""
        return self.grid_cases(gi, range(row, row + 1))[0]

    def resolve_case(self, given: dict) -> tuple[np.ndarray, str]:
        """Parameter vector and initial-state name of one case dict from ``grid_case``.

        A ``replica`` k >= 1 (``[ensemble]``) moves the initial position by a perturbation
        drawn from a generator seeded by the unperturbed parameters and k.
        """
        given = dict(given)
        name = given.pop("initial", REST)
        replica = int(given.pop(REPLICA, 0))
        params = resolve_params(given)
        if name != REST:
            start = self.config.initial[name].params(params["speed_hz"] if params["drive"] == 1.0 else 0.0,
                                                     params["R_d_m"])
            params = resolve_params({**given, **start})
        p = param_vector(params)
        if replica:
            p[P_X0_M], p[P_Y0_M] = np.array([p[P_X0_M], p[P_Y0_M]]) + perturbation(
                p, replica, self.config.ensemble.perturb_m)
        return p, name

    def block_cases(self, block: Block, with_labels: bool = False):
        """The parameter rows ``(n, N_PARAMS)`` and the case ids of one block (and, with
        ``with_labels``, a dict of the initial-state name and the replica of each row).

        Raises
        ------
        ConfigError
            For a combination of axis values that is impossible.
        """
        grid = self.config.grids[block.grid]
        s = self.settings[block.grid]
        rows, names, replicas = [], [], []
        for given in self.grid_cases(block.grid, range(block.offset, block.offset + block.n_cases)):
            replicas.append(int(given.get(REPLICA, 0)))
            try:
                p, name = self.resolve_case(given)
            except ValueError as exc:
                axes = {a.key: given[a.key] for a in grid.axes}
                raise ConfigError(f"{self.config.path}: grid[{block.grid}] ({grid.name}) case {axes}: {exc}") from None
            rows.append(p)
            names.append(name)
        P = np.array(rows)
        ids = [case_id(p, s) for p in P]
        return (P, ids, {"initial": names, REPLICA: replicas}) if with_labels else (P, ids)

    def digests(self) -> list[str]:
        """Every block's digest, checking every case on the way.

        Raises
        ------
        ConfigError
            For an impossible case, or for two cases that are the same (same parameters
            and settings, hence the same id: from two grids, or two initial states that
            start alike), naming both.  The ids are kept as 8-byte integers only, so the
            check costs 8 bytes a case.
        """
        digests, ids = [], []
        self._model_rows = {}
        for b in self.blocks:
            P, block_ids = self.block_cases(b)
            self._note_models(b, P)
            digests.append(block_digest(block_ids))
            ids.append(np.array([int(i, 16) for i in block_ids], dtype=np.uint64))
        every = np.concatenate(ids) if ids else np.zeros(0, dtype=np.uint64)
        ordered = np.sort(every)
        twins = ordered[1:][ordered[1:] == ordered[:-1]]
        if len(twins):
            rows = np.flatnonzero(every == twins[0])[:2]
            where = [self.describe(int(r)) for r in rows]
            raise ConfigError(f"{self.config.path}: grid: two cases are the same ({where[0]} and {where[1]}): "
                              f"each would be computed and stored twice")
        return digests

    def _note_models(self, block: Block, P: np.ndarray) -> None:
        for key, row in zip(map(tuple, P[:, [P_RING, P_CONTACT_LAW]]), P):
            self._model_rows.setdefault((block.grid, *key), row)

    def model_rows(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """One parameter row for each model (stator and contact law) each grid uses, with the grid's
        settings: what ``engine.core.compile_loops`` needs to compile every loop of the sweep.
        Noted by ``digests`` on its way through every case; computed here if it has not run."""
        if not hasattr(self, "_model_rows"):
            self._model_rows = {}
            for b in self.blocks:
                self._note_models(b, self.block_cases(b)[0])
        return [(row[None, :], self.settings[grid]) for (grid, *_), row in self._model_rows.items()]

    def describe(self, row: int) -> str:
        """Row ``row`` of the whole sweep as 'grid[i] (name) {axis: value, ...}'."""
        block = next(b for b in self.blocks if b.start <= row < b.stop)
        grid = self.config.grids[block.grid]
        given = self.grid_case(block.grid, block.offset + row - block.start)
        return f"grid[{block.grid}] ({grid.name}) {({a.key: given[a.key] for a in grid.axes})}"


@dataclass(frozen=True)
class CaseSet:
    """All cases of a (small) sweep at once, for tests and single-case tools."""

    P: np.ndarray
    grid_of_case: np.ndarray
    settings: np.ndarray
    case_ids: np.ndarray
    blocks: tuple[Block, ...]

    @property
    def n_cases(self) -> int:
        return len(self.case_ids)


def expand(config: SweepConfig) -> CaseSet:
    plan = Plan(config)
    plan.digests()  # refuses duplicate cases
    parts = [plan.block_cases(b) for b in plan.blocks]
    ids = [i for _, block_ids in parts for i in block_ids]
    return CaseSet(
        P=np.concatenate([P for P, _ in parts]),
        grid_of_case=np.concatenate([np.full(b.n_cases, b.grid) for b in plan.blocks]),
        settings=np.array(plan.settings), case_ids=np.array(ids), blocks=plan.blocks,
    )

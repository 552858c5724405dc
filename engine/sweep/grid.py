"""Expand a sweep config into cases, stable case ids, and blocks.

A case is one row of a ``(n_cases, N_PARAMS)`` parameter block plus the settings vector of
its sub-grid.  Its id is a hash of both, so the same physics under the same solver settings
has the same id in any sweep.  Blocks never cross sub-grids (they share one settings vector)
and depend only on the config, never on the worker count, so a rerun finds the same blocks.
"""
from __future__ import annotations

import hashlib
import itertools
from dataclasses import dataclass

import numpy as np

from ..cases import param_vector, resolve_params, settings_vector
from ..io.config import ConfigError, SweepConfig


@dataclass(frozen=True)
class Block:
    index: int
    grid: int  # index into CaseSet.grid_names / settings
    start: int  # rows [start, stop) of the case set
    stop: int
    digest: str  # hash of the block's case ids: a part is valid only for this exact block

    @property
    def n_cases(self) -> int:
        return self.stop - self.start


@dataclass(frozen=True)
class CaseSet:
    P: np.ndarray  # (n_cases, N_PARAMS)
    grid_of_case: np.ndarray  # (n_cases,) int
    grid_names: tuple[str, ...]
    settings: np.ndarray  # (n_grids, N_SETTINGS)
    case_ids: np.ndarray  # (n_cases,) str
    blocks: tuple[Block, ...]

    @property
    def n_cases(self) -> int:
        return len(self.case_ids)


def case_id(p: np.ndarray, s: np.ndarray) -> str:
    """Stable id of one case: a hash of its parameter and settings vectors (float64 bytes)."""
    digest = hashlib.sha256()
    digest.update(np.ascontiguousarray(p, dtype="<f8").tobytes())
    digest.update(np.ascontiguousarray(s, dtype="<f8").tobytes())
    return digest.hexdigest()[:16]


def grid_cases(grid) -> list[dict]:
    """The grid's cases as parameter dicts in user keys, the last axis varying fastest."""
    keys = [a.key for a in grid.axes]
    return [
        {**grid.fixed, "drive": grid.drive, **dict(zip(keys, combo))}
        for combo in itertools.product(*(a.values for a in grid.axes))
    ]


def expand(config: SweepConfig) -> CaseSet:
    """All cases and blocks of a config.

    Raises
    ------
    ConfigError
        If a combination of axis values is impossible (for example a gap beyond the
        divergence radius), naming the grid and the values.
    """
    rows, grid_of_case, ids, blocks, settings = [], [], [], [], []
    for gi, grid in enumerate(config.grids):
        s = settings_vector(grid.solver)
        settings.append(s)
        start = len(rows)
        for given in grid_cases(grid):
            try:
                p = param_vector(resolve_params(given))
            except ValueError as exc:
                axes = {a.key: given[a.key] for a in grid.axes}
                raise ConfigError(f"{config.path}: grid[{gi}] ({grid.name}) case {axes}: {exc}") from None
            rows.append(p)
            ids.append(case_id(p, s))
            grid_of_case.append(gi)
        stop = len(rows)
        for b0 in range(start, stop, config.block_size):
            b1 = min(b0 + config.block_size, stop)
            digest = hashlib.sha256("".join(ids[b0:b1]).encode()).hexdigest()[:16]
            blocks.append(Block(len(blocks), gi, b0, b1, digest))
    case_ids = np.array(ids)
    if len(set(ids)) != len(ids):
        _, first = np.unique(case_ids, return_index=True)
        dup = sorted(set(range(len(ids))) - set(first))[0]
        raise ConfigError(f"{config.path}: case {dup} repeats an earlier case exactly (same parameters and settings)")
    return CaseSet(
        P=np.array(rows), grid_of_case=np.array(grid_of_case), grid_names=tuple(g.name for g in config.grids),
        settings=np.array(settings), case_ids=case_ids, blocks=tuple(blocks),
    )

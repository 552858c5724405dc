"""How long a sweep takes: the cost of its cases, per grid, from a sample or from the blocks done so far.

A map's cost sits in a few kinds of cell (rolling contact, slow run-ups), and its grids differ tens of
times in cost per case, so one mean over a few cases says little.  ``CostModel`` keeps each grid's
cases, those timed and their seconds: the time left is each grid's cases left times its mean cost.
``--dry-run`` fills it from a sample (``sample_costs``): cases from every grid in a spread order, the
next one from the grid whose mean is least sure, until the estimate is sure to ``TARGET_ERROR`` or
the sample has cost ``BUDGET_FRACTION`` of the run it estimates.  A sweep's progress line fills it
from its finished blocks, which run in ``interleaved`` order: every stretch of blocks holds every
grid in its share, spread over its axes, so the blocks done are a sample of the map.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np


#: A dry run's sample stops once its estimate's standard error is below this share of it ...
TARGET_ERROR = 0.04
#: ... or once it has taken this share of the wall time it estimates, taken at its upper bound (the estimate
#: plus two standard errors): a first sample of cheap cells says the run is short, and would stop the
#: sample before it meets the dear ones.  At most a tenth of the run where that bound holds the run.
BUDGET_FRACTION = 0.04
#: Cases each grid gives the sample first, a round of one from each grid at a time, before the least sure
#: grid is chosen: a map's costs spread over ten times and more (the rigid ring's cells from 0.5 ms to
#: 0.45 s), so a few cases said little of a grid.  On the rigid ring's map, the mean of a grid's first 16
#: cases in spread order was 0.66 of the truth, of 32 0.82, of 64 0.94.
FIRST_PER_GRID = 32
#: The golden ratio's fractional part: the k-th of n cases in a spread order is floor(frac(k g) n), which
#: fills the grid's rows evenly at every length of the order (a low-discrepancy sequence).
GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0


def spread_order(n: int) -> list[int]:
    """The indices 0..n-1 in an order of which every prefix covers the range evenly: the k-th is
    floor(frac(k g) n), g the golden ratio's fractional part, taken where it first falls (a
    low-discrepancy sequence), then the indices it never reached."""
    return _first_met((int((k * GOLDEN) % 1.0 * n) for k in range(4 * n + 16)), n)


def spread_rows(shape, seed: int = 0) -> list[int]:
    """Every row of a grid of axes of lengths ``shape`` (the last axis fastest), in an order of which every
    prefix covers each axis evenly: rounds of Latin hypercubes, each of as many rows as the longest axis,
    in which every axis takes each of its levels equally often (to one), the levels of each axis in a
    shuffled order of their own (``seed``: the same order every time).  A row met again is passed over,
    and the rows never met come last.  (A cycle through each axis in turn would tie axes whose lengths
    share a factor: of 17 x 6 x 3 rows, gap and torque would meet in 6 of their 18 pairs.)"""
    rng = np.random.default_rng(seed)
    shape = tuple(int(n) for n in shape)
    total = math.prod(shape)
    size = max(shape, default=1)

    def rounds():
        for _ in range(4 * total // size + 16):
            columns = [rng.permutation(np.resize(rng.permutation(n), size)) for n in shape]
            yield from (int(np.ravel_multi_index(levels, shape)) if shape else 0 for levels in zip(*columns))

    return _first_met(rounds(), total)


def _first_met(candidates, total: int) -> list[int]:
    """0..total-1 in the order ``candidates`` first meets them, then those it never meets."""
    seen, order = set(), []
    for i in candidates:
        if i not in seen:
            seen.add(i)
            order.append(i)
            if len(order) == total:
                return order
    return order + [i for i in range(total) if i not in seen]


def interleaved(blocks) -> list:
    """``blocks`` (each with its ``grid``) in the order a sweep runs them: each grid's blocks in a spread
    order, the grids merged by how far through each one is, so that any prefix holds every grid in its
    share of the blocks."""
    by_grid: dict[int, list] = {}
    for block in blocks:
        by_grid.setdefault(block.grid, []).append(block)
    keyed = []
    for grid_blocks in by_grid.values():
        n = len(grid_blocks)
        keyed += [((rank + 0.5) / n, block.index, grid_blocks[i]) for rank, i in enumerate(spread_order(n))]
    return [block for _, _, block in sorted(keyed, key=lambda k: (k[0], k[1]))]


@dataclass
class GridCost:
    cases: int  # the grid's cases still to run
    timed: int = 0  # cases timed (sampled, or in finished blocks)
    seconds: float = 0.0  # their kernel seconds
    squares: float = 0.0  # the sum of their squares, where each was timed alone (a sample)

    @property
    def mean(self) -> float:
        return self.seconds / self.timed if self.timed else math.nan


@dataclass
class CostModel:
    """Per grid, the cases to run and the cost of those timed; what is left, in kernel seconds."""

    grids: list[GridCost] = field(default_factory=list)

    @classmethod
    def of(cls, cases_per_grid) -> "CostModel":
        return cls([GridCost(int(n)) for n in cases_per_grid])

    def observe(self, grid: int, cases: int, seconds: float, done: bool = True, alone: bool = False) -> None:
        """``cases`` cases of ``grid`` took ``seconds`` (kernel time); ``done``: they are no longer to run;
        ``alone``: one case, timed on its own (its square counts in the spread)."""
        g = self.grids[grid]
        g.timed += cases
        g.seconds += seconds
        if alone:
            g.squares += seconds * seconds
        if done:
            g.cases = max(0, g.cases - cases)

    def _mean(self, g: GridCost) -> float:
        """A grid's mean cost, or where it has none timed yet, the mean of every case timed."""
        if g.timed:
            return g.mean
        timed = sum(h.timed for h in self.grids)
        return sum(h.seconds for h in self.grids) / timed if timed else math.nan

    def remaining_s(self) -> float:
        """Kernel seconds the cases still to run should take (NaN before any case is timed)."""
        return sum(g.cases * self._mean(g) for g in self.grids if g.cases)

    def standard_error_s(self) -> float:
        """The standard error of ``remaining_s`` where the cases timed alone are a sample of those to run
        (stratified sampling, with the finite-population correction); inf for a grid with fewer than two."""
        variance = 0.0
        for g in self.grids:
            if not g.cases:
                continue
            if g.timed < 2:
                return math.inf
            spread = max(0.0, (g.squares - g.seconds * g.mean) / (g.timed - 1))
            variance += g.cases**2 * spread / g.timed * max(0.0, 1.0 - g.timed / g.cases)
        return math.sqrt(variance)

    def least_sure(self, taken=None) -> int | None:
        """The grid whose next case would cut the estimate's variance most (greedy Neyman allocation), or
        None once every case of every grid is timed; ``taken``: cases already picked per grid, not yet
        timed."""
        best, gain = None, -1.0
        for i, g in enumerate(self.grids):
            n = g.timed + (taken or {}).get(i, 0)
            if n >= g.cases:
                continue
            if g.timed < 2:
                return i
            spread = max(0.0, (g.squares - g.seconds * g.mean) / (g.timed - 1))
            cut = g.cases**2 * spread * (1.0 / n - 1.0 / (n + 1))
            if cut > gain:
                best, gain = i, cut
        return best


@dataclass
class Estimate:
    seconds: float  # wall time on the workers
    low: float  # the estimate less two standard errors, and plus them
    high: float
    timed: int  # cases timed
    spent_s: float  # what timing them took

    def sentence(self, where: str) -> str:
        sure = (f"between {self.low:.0f} and {self.high:.0f} s (two standard errors of the sample)"
                if math.isfinite(self.high) else "the sample was too small to say how sure")
        return (f"estimated run time: {self.seconds:.0f} s on {where}, {sure}; from {self.timed} cases timed in "
                f"{self.spent_s:.1f} s")


def sample_costs(cases_per_grid, run_case_s, workers: int, overhead_s: float = 0.0, clock=time.perf_counter) -> Estimate:
    """Time cases until the estimate is sure to ``TARGET_ERROR`` or the sample has cost ``BUDGET_FRACTION``
    of the wall time it estimates (at its upper bound).  ``run_case_s(grid, k)`` runs the grid's k-th case
    of its spread order and returns its kernel seconds; ``workers`` run side by side on as many threads, as
    the sweep's would, each given its next case as it finishes one.  ``overhead_s``: the sweep's own Python
    work on top of the kernels (making and writing the rows), which the workers do not share.  The wall
    time is the kernel time shared by ``workers``."""
    from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait

    workers = max(1, workers)
    model = CostModel.of(cases_per_grid)  # its cases stay the whole grid's: the sample is of them all
    first = [(grid, k) for k in range(FIRST_PER_GRID) for grid, g in enumerate(model.grids) if k < g.cases]
    taken: dict[int, int] = {}  # cases picked per grid (timed or running)
    start = clock()

    def bounds():
        kernel = model.remaining_s()
        error = model.standard_error_s()
        return kernel, kernel / workers + overhead_s, error

    def next_pick():
        kernel, wall, error = bounds()
        if clock() - start >= BUDGET_FRACTION * (wall + 2.0 * error / workers):
            return None
        if first:  # the first rounds: a case of each grid in turn
            pick = first.pop(0)
        else:
            grid = model.least_sure(taken)
            if grid is None or error <= TARGET_ERROR * kernel:
                return None
            pick = (grid, taken.get(grid, 0))
        taken[pick[0]] = taken.get(pick[0], 0) + 1
        return pick

    with ThreadPoolExecutor(workers) as pool:
        running = {}
        while True:
            while len(running) < workers and (pick := next_pick()) is not None:
                running[pool.submit(run_case_s, *pick)] = pick
            if not running:
                break
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            for future in done:
                model.observe(running.pop(future)[0], 1, future.result(), done=False, alone=True)
    kernel, wall, error = bounds()
    spread = 2.0 * error / workers
    return Estimate(wall, max(overhead_s, wall - spread), wall + spread, sum(g.timed for g in model.grids),
                    clock() - start)

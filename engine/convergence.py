"""Are the maps' columns converged in the numerical settings?  A study, and its table.

For a few cases that stand for the regimes of the friction map, each window metric is
computed at the default settings and again as one setting is refined, the others held at
their defaults: the friction regularisation speed ``v_eps_m_s``, the relative tolerance
``rtol`` and the impact step guard ``impact_step_fraction``.  A column is converged in a
setting when the default's value lies within ``TOLERANCE`` (1 %) of the finest value's, or
both are below the column's noise floor.  Chaotic cases (impacting) are not expected to
converge point by point: their trajectories part however tight the tolerance, and only
statistics over ensembles can (``[ensemble]``).

``python -m engine.convergence`` prints the table; ``--write docs/convergence.md`` writes it
with the sentences that follow from it.  Every verdict there is computed here.
"""
from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from pathlib import Path

from .api import simulate

TOLERANCE = 0.01
#: Below these magnitudes a column is at its noise floor, and a relative change means nothing.
FLOORS = {"win_amp_mean_m": 1e-7, "win_amp_max_m": 1e-7, "whirl_ratio": 1e-3, "win_fn_mean_n": 1e-2,
          "win_fn_max_n": 1e-2, "win_contact_fraction": 1e-3, "slip_ratio": 1e-3, "torque_mean_nm": 1e-4}
COLUMNS = tuple(FLOORS)

#: Cases that stand for the maps' regimes (constant speed, 4 s, window [2, 4] s): Table 1's rotor, and the
#: rig as built's dry whip.
CASES = {
    "rolling, mu 0.3, 2.29 Hz": {"mu": 0.3, "speed_hz": 2.29},
    "rolling, mu 0.3, 6 Hz": {"mu": 0.3, "speed_hz": 6.0},
    "impacting, mu 0.01, 2.29 Hz": {"mu": 0.01, "speed_hz": 2.29},
    "impacting, mu 0.05, 3.19 Hz, gap 1.6 mm": {"mu": 0.05, "speed_hz": 3.19, "gap_mm": 1.6},
    "no contact, mu 0.1, 1 Hz": {"mu": 0.1, "speed_hz": 1.0},
    # The flagship's rig as built (engine.rig): its dry whip at the experiment's point.
    "dry whip on the rig, mu 0.3, 12 Hz": {"rig": "paper", "mu": 0.3, "speed_hz": 12.0},
}
#: Each setting's default and its refinements, finest last.
STUDIES = {
    "v_eps_m_s": (1e-2, 3e-3, 1e-3, 3e-4),
    "rtol": (1e-6, 1e-8, 1e-10),
    "impact_step_fraction": (0.25, 0.1, 0.05),
}
T_END_S = 4.0


@dataclass(frozen=True)
class Change:
    case: str
    setting: str
    column: str
    default: float
    finest: float
    regime_default: str
    regime_finest: str

    @property
    def relative(self) -> float:
        """|default / finest - 1|, 0 where both are at the noise floor, inf where one is NaN."""
        floor = FLOORS.get(self.column, 0.0)
        if math.isnan(self.default) and math.isnan(self.finest):
            return 0.0
        if math.isnan(self.default) or math.isnan(self.finest):
            return math.inf
        if abs(self.default) <= floor and abs(self.finest) <= floor:
            return 0.0
        return abs(self.default - self.finest) / max(abs(self.finest), floor)

    @property
    def converged(self) -> bool:
        return self.relative <= TOLERANCE and self.regime_default == self.regime_finest


def study(cases=CASES, studies=STUDIES, columns=COLUMNS, t_end_s: float = T_END_S) -> list[Change]:
    """Every (case, setting, column): the default's value against the finest refinement's."""
    changes = []
    for case, params in cases.items():
        base = simulate(t_end_s=t_end_s, **params)
        for setting, values in studies.items():
            finest = simulate(t_end_s=t_end_s, **params, **{setting: values[-1]})
            for column in columns:
                changes.append(Change(case, setting, column, float(base[column]), float(finest[column]),
                                      base["regime"], finest["regime"]))
    return changes


def verdicts(changes: list[Change]) -> list[str]:
    """The sentences the table supports, one per setting: which columns are converged in it,
    in which cases, and which are not."""
    lines = []
    for setting in dict.fromkeys(c.setting for c in changes):
        mine = [c for c in changes if c.setting == setting]
        bad = [c for c in mine if not c.converged]
        if not bad:
            lines.append(f"- `{setting}`: every column of every case is converged to {TOLERANCE:.0%} at the default.")
            continue
        by_case: dict[str, list[str]] = {}
        for c in bad:
            by_case.setdefault(c.case, []).append(f"`{c.column}` ({_pct(c.relative)})")
        regime_flips = sorted({c.case for c in bad if c.regime_default != c.regime_finest})
        parts = "; ".join(f"{case}: {', '.join(cols)}" for case, cols in by_case.items())
        line = f"- `{setting}`: not converged to {TOLERANCE:.0%} at the default in {parts}."
        if regime_flips:
            line += f" The regime label itself changes in: {', '.join(regime_flips)}."
        lines.append(line)
    return lines


def _pct(x: float) -> str:
    return "label" if math.isinf(x) else f"{x:.1%}"


def table(changes: list[Change]) -> list[str]:
    """A Markdown table: one row per case and setting, the relative change of each column."""
    columns = list(dict.fromkeys(c.column for c in changes))
    head = ["case", "setting", "regime (default / finest)", *[f"`{c}`" for c in columns]]
    rows = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    keys = list(dict.fromkeys((c.case, c.setting) for c in changes))
    for case, setting in keys:
        mine = {c.column: c for c in changes if c.case == case and c.setting == setting}
        first = next(iter(mine.values()))
        regimes = (first.regime_default if first.regime_default == first.regime_finest
                   else f"{first.regime_default} / **{first.regime_finest}**")
        cells = [(_pct(mine[col].relative) if mine[col].converged else f"**{_pct(mine[col].relative)}**")
                 for col in columns]
        rows.append(f"| {case} | {setting} | {regimes} | " + " | ".join(cells) + " |")
    return rows


def report(changes: list[Change]) -> str:
    refined = ", ".join(f"`{k}` {v[0]:g} -> {v[-1]:g}" for k, v in STUDIES.items())
    return "\n".join([
        "# Convergence of the maps' columns in the numerical settings",
        "",
        "Generated by `python -m engine.convergence --write docs/convergence.md`; every sentence below is",
        "computed from the table (`engine/convergence.py`).",
        "",
        f"Each cell is |default / finest − 1| of a window metric ({T_END_S:g} s, window from half-time), one",
        f"setting refined at a time ({refined}), the others at their defaults. Bold: above {TOLERANCE:.0%}, or",
        "the regime label changed. Chaotic impacting cases are not expected to converge point by point: their",
        "trajectories part however tight the tolerance (see the ensembles of `sweeps/onset.toml`).",
        "",
        *table(changes),
        "",
        "What the table says:",
        "",
        *verdicts(changes),
        "",
        "Why, where it happens (mechanisms, not results):",
        "",
        "- In rolling the regularised friction law lets the contact point slip at a speed of order `v_eps_m_s`,",
        "  so `slip_ratio` there follows `v_eps_m_s` by construction, and so do the small friction torque the",
        "  drive must supply (`torque_mean_nm`, of order 1e-4 N m, whose relative changes are large) and the",
        "  peaks of a slightly slipping contact.",
        "- Impacting cases near the onset of backward whirl are chaotic: a change of tolerance or step guard",
        "  moves each impact a little, the trajectories part, and window statistics over a few seconds differ",
        "  by as much as the motion varies. Only statistics over many starts (`[ensemble]`) converge there.",
        "",
        "The defaults are kept (" + ", ".join(f"`{k}` {v[0]:g}" for k, v in STUDIES.items()) + "): the columns above",
        "that are not converged are flagged here rather than hidden, and a finer `v_eps_m_s` makes rolling",
        "stiff for the explicit integrator (issue: stiff integration).",
        "",
    ])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m engine.convergence", description=__doc__.splitlines()[0])
    parser.add_argument("--write", metavar="FILE", help="write the Markdown report here (e.g. docs/convergence.md)")
    args = parser.parse_args(argv)
    text = report(study())
    if args.write:
        Path(args.write).write_text(text)
        print(f"-> {args.write}", file=sys.stderr)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())

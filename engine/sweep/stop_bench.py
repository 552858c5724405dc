"""``python -m engine.bench --stop``: a map with its ``stop_beyond_model_s`` against the same map without it.

Both runs go side by side on one machine (whole sweeps, 2 workers, alternating when repeated); the rows
are matched cell by cell on their grid and axes.  ``stop_comparison`` works the numbers out and
``comparison_lines`` says them; ``--write`` puts them in docs/performance.md between its markers.
"""
from __future__ import annotations

import re
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from .bench import _run

ROOT = Path(__file__).resolve().parents[2]
#: The cells are matched on these (the axes of every shipped map).
CELL_KEYS = ("grid", "mu", "gap_m", "speed_hz", "torque_scale")
#: docs/performance.md's section the comparison fills.
BEGIN, END = "<!-- stop comparison: python -m engine.bench --stop --write -->", "<!-- end of stop comparison -->"

def without_stop(config_text: str) -> str:
    """The config ``config_text`` with its ``stop_beyond_model_s`` set to 0 wherever it is given."""
    off, n = re.subn(r"^(\s*stop_beyond_model_s\s*=\s*)[^#\n]*", r"\g<1>0.0  ", config_text, flags=re.M)
    if not n:
        raise ValueError("the config sets no stop_beyond_model_s: there is nothing to compare")
    return off


def _cells(df: pd.DataFrame) -> pd.DataFrame:
    keys = [k for k in CELL_KEYS if k in df]
    frame = df.copy()
    frame["grid"] = frame["grid"].astype(str)
    return frame.set_index(keys).sort_index()


def stop_comparison(without: pd.DataFrame, with_stop: pd.DataFrame, wall_without: float, wall_with: float) -> dict:
    """The numbers of the comparison: per kind of cell (constant speed, run-up), how many there are, how many
    stopped, how many regime labels and run-up outcomes changed (and the changed cells themselves), the
    in-range cells each run finds, and the wall times."""
    a, b = _cells(without), _cells(with_stop)
    if not a.index.equals(b.index):
        raise ValueError("the two maps do not hold the same cells")
    stopped = b["beyond_model_stop_s"].notna()
    motor = (b["runup_outcome"] != "none").to_numpy()
    changed = (a["regime"] != b["regime"]).to_numpy()
    outcome_changed = (a["runup_outcome"] != b["runup_outcome"]).to_numpy()
    cells = []
    for i in np.flatnonzero(changed & ~motor):
        cells.append({"cell": dict(zip(a.index.names, a.index[i])), "without": a["regime"].iloc[i],
                      "with": b["regime"].iloc[i], "stop_s": float(b["beyond_model_stop_s"].iloc[i]),
                      "in_range_without": bool(a["in_model_range"].iloc[i]),
                      "onset_without_s": float(a["backward_onset_s"].iloc[i]),
                      "share_without": float(a["win_contact_fraction"].iloc[i]),
                      "share_with": float(b["win_contact_fraction"].iloc[i]),
                      "slip_without": float(a["slip_ratio"].iloc[i]), "slip_with": float(b["slip_ratio"].iloc[i]),
                      "trusted_without": bool(a["valid"].iloc[i] and a["in_model_range"].iloc[i]),
                      "stretch_from_s": float(b["win_start_s"].iloc[i]),
                      "window_without": (float(a["win_start_s"].iloc[i]), float(a["t_final_s"].iloc[i]))})
    outcomes, runup_labels = {}, {}
    for i in np.flatnonzero(changed & motor):
        key = f"{a['regime'].iloc[i]} -> {b['regime'].iloc[i]}"
        runup_labels[key] = runup_labels.get(key, 0) + 1
    for i in np.flatnonzero(outcome_changed & motor):
        key = f"{a['runup_outcome'].iloc[i]} -> {b['runup_outcome'].iloc[i]}"
        outcomes[key] = outcomes.get(key, 0) + 1
    return {
        "constant_speed": int((~motor).sum()), "runups": int(motor.sum()),
        "stopped_constant_speed": int((stopped.to_numpy() & ~motor).sum()),
        "stopped_runups": int((stopped.to_numpy() & motor).sum()),
        "same_constant_speed": int((~changed & ~motor).sum()), "changed_cells": cells,
        "runup_labels_changed": int((changed & motor).sum()), "runup_label_changes": runup_labels,
        "runup_outcomes_changed": outcomes,
        "in_range_without": int(a["in_model_range"].sum()), "in_range_with": int(b["in_model_range"].sum()),
        "in_range_lost": int((a["in_model_range"] & ~b["in_model_range"]).sum()),
        "wall_without_s": wall_without, "wall_with_s": wall_with,
    }


def _why(cell: dict) -> str:
    """Why a constant-speed cell's label at its stop differs from the full run's, from its numbers."""
    start, end = cell["window_without"]
    if cell["with"] == "backward_rolling" and cell["share_with"] > cell["share_without"]:
        return (f"the full run's window [{start:g}, {end:g}] s held its passage into rolling (contact share "
                f"{cell['share_without']:.2f} over it); it rolled steadily from {cell['stretch_from_s']:.2f} s on "
                f"(share {cell['share_with']:.2f})")
    if {cell["with"], cell["without"]} == {"backward_rolling", "backward_slipping"}:
        trusted = "" if cell["trusted_without"] else "; the full run's cell is not trusted either (invalid or out of range)"
        return (f"its slip ratio was {cell['slip_with']:.3f} at the stop ({cell['stop_s']:.2f} s) and "
                f"{cell['slip_without']:.3f} over [{start:g}, {end:g}] s, the torsion's start-up still decaying"
                f"{trusted}")
    if np.isfinite(cell["onset_without_s"]) and cell["onset_without_s"] > cell["stop_s"]:
        return (f"its backward whirl set in to stay at {cell['onset_without_s']:.2f} s, after the stop at "
                f"{cell['stop_s']:.2f} s")
    if cell["in_range_without"]:
        return "the full run came back into the model's range by its window"
    return (f"its contact share went from {cell['share_with']:.2f} at the stop ({cell['stop_s']:.2f} s) to "
            f"{cell['share_without']:.2f} over [{start:g}, {end:g}] s")


def comparison_lines(c: dict, config: str) -> list[str]:
    """The comparison as markdown lines: what is said follows from the numbers of ``stop_comparison``."""
    n, same = c["constant_speed"], c["same_constant_speed"]
    ratio = c["wall_with_s"] / c["wall_without_s"]
    lines = [f"`sweeps/{config}.toml` with its `stop_beyond_model_s` against the same map with it off, side by side "
             f"(whole sweeps, 2 workers): **{c['wall_with_s']:.1f} s against {c['wall_without_s']:.1f} s of sweeping, "
             f"{ratio:.3f}x the wall time** ({'at most' if ratio <= 0.2 else 'more than'} a fifth).", "",
             f"- Constant speed: {c['stopped_constant_speed']} of {n} cells stop beyond the model's range; the regime "
             f"label of **{same} of {n} ({100.0 * same / n:.1f} %)** is the same."]
    if c["changed_cells"]:
        lines += ["", "| mu | gap (mm) | speed (Hz) | without the stop | with it | why |", "|---|---|---|---|---|---|"]
    for cell in c["changed_cells"]:
        where = cell["cell"]
        lines.append(f"| {where['mu']:g} | {where['gap_m'] * 1e3:g} | {where['speed_hz']:.3g} | {cell['without']} | "
                     f"{cell['with']} | {_why(cell)} |")
    if c["changed_cells"]:
        lines.append("")
    changes = c["runup_outcomes_changed"]
    told = "; ".join(f"{v} {k}" for k, v in sorted(changes.items())) if changes else "none"
    relabelled = "; ".join(f"{v} {k}" for k, v in sorted(c["runup_label_changes"].items(), key=lambda kv: -kv[1]))
    lines.append(f"- Run-ups: {c['stopped_runups']} of {c['runups']} stop beyond the range; "
                 f"{c['runup_labels_changed']} regime labels change ({relabelled or 'none'}): a stopped run-up is "
                 f"judged on the stretch it stopped on, the regime it left the range in, where without the stop its "
                 f"window is its whole climb from half its target speed, through its resonance, to the target. Its "
                 f"outcome becomes beyond_model: outcome changes {told}.")
    lines.append(f"- In the model's range: {c['in_range_without']} cells without the stop, {c['in_range_with']} with "
                 f"it; {c['in_range_lost']} cells in range without it are out of range with it (each left the range for "
                 f"the hold, and stopped there: without the stop it came back into the range by its window, or its "
                 f"window, a run-up's whole climb, averaged the stretch beyond with the rest).")
    return lines


def write_section(text: str, lines: list[str]) -> str:
    """``text`` (docs/performance.md) with the section between ``BEGIN`` and ``END`` replaced by ``lines``."""
    if BEGIN not in text or END not in text:
        raise ValueError(f"docs/performance.md has no {BEGIN!r} ... {END!r} section")
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    return head + BEGIN + "\n" + "\n".join(lines) + "\n" + END + tail


def bench_stop(config: str = "rigid_ring", repeats: int = 1, write: bool = False) -> dict:
    """Run ``sweeps/<config>.toml`` with and without its stop, alternating ``repeats`` times (each a whole
    sweep on 2 workers in a fresh process, ``engine.sweep.bench._run``); print the comparison (the median
    wall times), and with ``write`` put it in docs/performance.md (the section is the rigid ring's:
    ``write`` is refused for another map)."""
    if write and config != "rigid_ring":
        raise ValueError("docs/performance.md's section is the rigid ring's map: --write takes no other")
    text = (ROOT / "sweeps" / f"{config}.toml").read_text()
    off = without_stop(text)
    walls = {"without": [], "with": []}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for _ in range(repeats):
            for name, config_text in (("without", off), ("with", text)):
                (tmp / name).mkdir(exist_ok=True)
                walls[name].append(_run(config_text, 2, tmp / name)["wall_s"])
                print(f"  {config} {name} the stop: {walls[name][-1]:.1f} s of sweeping", flush=True)
        c = stop_comparison(pd.read_parquet(tmp / "without" / "out"), pd.read_parquet(tmp / "with" / "out"),
                            float(np.median(walls["without"])), float(np.median(walls["with"])))
    lines = comparison_lines(c, config)
    print("\n".join(lines))
    if write:
        page = ROOT / "docs" / "performance.md"
        page.write_text(write_section(page.read_text(), lines))
        print(f"written to {page}")
    return c

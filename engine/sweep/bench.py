"""Sweep measurements for ``make bench``: 2 workers against 1, overhead, memory."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

MIX = """
name = "bench_mix"
block_size = {block_size}
[solver]
t_end_s = {t_end}
[[grid]]
name = "cs"
drive = "constant_speed"
[grid.axes]
mu = {{ start = 0.0, stop = 0.4, num = {n_mu} }}
gap_mm = {{ start = 0.5, stop = 2.0, num = {n_gap} }}
speed_hz = {{ start = 1.0, stop = 12.0, num = {n_speed} }}
"""

# Runs in a fresh process so that its peak RSS is the sweep's own.
_CHILD = """
import json, resource, sys, time
from engine.io.config import load_config
from engine.sweep.run import run_sweep
config = load_config(sys.argv[1])
t0 = time.perf_counter()
result = run_sweep(config, out=sys.argv[2], workers=int(sys.argv[3]), progress=False, force=True)
print(json.dumps({"wall_s": result.wall_s, "kernel_s": result.kernel_s, "n": result.n_computed,
                  "total_s": time.perf_counter() - t0,
                  "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def _run(config_text: str, workers: int, tmp: Path) -> dict:
    path = tmp / "bench.toml"
    path.write_text(textwrap.dedent(config_text))
    proc = subprocess.run([sys.executable, "-c", _CHILD, str(path), str(tmp / "out"), str(workers)],
                          capture_output=True, text=True, check=True)
    return json.loads(proc.stdout.strip().splitlines()[-1])


def bench_sweep() -> None:
    print("== sweep engine ==")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        mix = MIX.format(block_size=8, t_end=2.0, n_mu=5, n_gap=4, n_speed=16)  # 320 cases, 40 blocks
        _run(mix, 1, tmp)  # warm the compiled-code cache for the children below
        one = _run(mix, 1, tmp)
        two = _run(mix, 2, tmp)
        print(f"320-case mix (t_end 2 s, 40 blocks): 1 worker {one['wall_s']:.2f} s, 2 workers {two['wall_s']:.2f} s: "
              f"speed-up {one['wall_s'] / two['wall_s']:.2f}x")
        for label, r, w in (("1 worker", one, 1), ("2 workers", two, 2)):
            print(f"  {label}: wall / (summed in-kernel time / workers) = {r['wall_s'] * w / r['kernel_s']:.3f}"
                  f" ({r['kernel_s']:.2f} s in kernels)")
        for n_speed in (25, 250):
            # 20 x 20 x n_speed cases at t_end 0.05 s: the cost is in the bookkeeping, not the physics.
            text = MIX.format(block_size=128, t_end=0.05, n_mu=20, n_gap=20, n_speed=n_speed)
            r = _run(text, 2, tmp)
            print(f"{r['n']:>7d} cases (t_end 0.05 s): peak RSS {r['rss_mb']:.0f} MB, wall {r['wall_s']:.1f} s, "
                  f"{r['n'] / r['wall_s']:.0f} cases/s")


#: The model variants of the paper's map: each its ``[fixed]`` lines added to ``sweeps/paper_friction.toml``'s.
MODEL_VARIANTS = (
    ("kelvin_voigt, fixed ring (the paper's)", ""),
    ("hunt_crossley n = 1, e = 0.8", 'contact_law = "hunt_crossley"\n'),
    ("hunt_crossley n = 1.5, e = 0.8", 'contact_law = "hunt_crossley"\nhc_exponent = 1.5\n'),
    ("kelvin_voigt, flexible ring", 'ring = "flexible"\n'),
)


def bench_models() -> None:
    """The paper's map (2142 cases, 2 workers) under each contact law and with a flexible ring."""
    print("== the paper's map under each model (sweeps/paper_friction.toml, 2 workers) ==")
    flagship = (Path(__file__).resolve().parents[2] / "sweeps" / "paper_friction.toml").read_text()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for label, extra in MODEL_VARIANTS:
            text = flagship.replace("[fixed]\n", "[fixed]\n" + extra, 1)
            _run(text.replace('name = "paper_friction"', 'name = "bench_model_warm"').replace(
                "num = 17", "num = 2"), 1, tmp)  # compile (a flexible ring has its own loop) outside the timing
            r = _run(text, 2, tmp)
            print(f"{label:<42} {r['wall_s']:6.1f} s wall, {r['kernel_s']:6.1f} s in kernels ({r['n']} cases)")


BOUNDARY = """
name = "bench_boundary"
[solver]
t_end_s = 4.0
[[grid]]
name = "cs"
drive = "constant_speed"
[grid.axes]
gap_mm = [0.9]
speed_hz = [2.0, 3.0, 5.0, 8.0]
[boundary]
axis = "mu"
start = 0.0
stop = 0.4
coarse = 5
tolerance = 0.005
predicate = "backward"
"""

DENSE = """
name = "bench_dense"
block_size = 16
[solver]
t_end_s = 4.0
[[grid]]
name = "cs"
drive = "constant_speed"
[grid.axes]
gap_mm = [0.9]
speed_hz = [2.0, 3.0, 5.0, 8.0]
mu = { start = 0.0, stop = 0.4, num = 81 }
"""


def bench_boundary() -> None:
    """The boundary search against the dense grid (spacing = its tolerance) it should reproduce."""
    import time

    import numpy as np
    import pandas as pd

    from ..io.config import load_config
    from .boundary import BoundarySearch
    from .run import run_sweep

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "b.toml").write_text(textwrap.dedent(BOUNDARY))
        (tmp / "d.toml").write_text(textwrap.dedent(DENSE))
        t0 = time.perf_counter()
        crossings, info = BoundarySearch(load_config(tmp / "b.toml"), out=tmp / "b", workers=2, progress=False).run()
        t_boundary = time.perf_counter() - t0
        t0 = time.perf_counter()
        dense = run_sweep(load_config(tmp / "d.toml"), out=tmp / "d", workers=2, progress=False)
        t_dense = time.perf_counter() - t0
        df = pd.read_parquet(tmp / "d")
        worst, missing, extra = 0.0, 0, 0
        for speed, one in df.sort_values("mu").groupby("speed_hz"):
            back = (one["whirl_direction"] == "backward").to_numpy()
            mu = one["mu"].to_numpy()
            dense_x = [0.5 * (mu[i] + mu[i + 1]) for i in range(len(mu) - 1) if back[i] != back[i + 1]]
            found = sorted(crossings.loc[np.isclose(crossings["speed_hz"], speed), "estimate"])
            for x in found:
                nearest = min((abs(x - d) for d in dense_x), default=np.inf)
                worst = max(worst, nearest)
            missing += max(0, len(dense_x) - len(found))
            extra += max(0, len(found) - len(dense_x))
        print(f"boundary search vs dense grid (gap 0.9 mm, 4 speeds, mu 0-0.4 at 0.005): "
              f"{info['cases']} cases in {t_boundary:.1f} s against {dense.n_cases} in {t_dense:.1f} s "
              f"({dense.n_cases / info['cases']:.1f}x fewer cases, {t_dense / t_boundary:.1f}x less time); "
              f"{len(crossings)} crossings found, largest distance to a dense-grid crossing {worst:.4f}; "
              f"dense-grid crossings without a match: {missing} (the search brackets only the changes "
              f"its coarse scan sees), extra crossings: {extra}")


if __name__ == "__main__":
    bench_sweep()
    bench_boundary()


def bench_eta(config: str = "friction") -> None:
    """The progress line's ETA against the time really left, at a quarter, half and three quarters of a
    run of ``sweeps/<config>.toml`` (2 workers, into a temporary folder)."""
    from ..io.config import load_config
    from . import run
    from .progress import Progress

    marks = []

    class Recorded(Progress):
        def update(self, *args, **kwargs):
            super().update(*args, **kwargs)
            marks.append((self.clock() - self.started, self.done, self.eta_s()))

    real, run.Progress = run.Progress, Recorded
    try:
        with tempfile.TemporaryDirectory() as tmp, open(os.devnull, "w") as quiet:
            run.run_sweep(load_config(Path(__file__).resolve().parents[2] / "sweeps" / f"{config}.toml"),
                          out=Path(tmp) / config, workers=2, progress=True, stream=quiet)
    finally:
        run.Progress = real
    total = marks[-1][0]
    for share in (0.25, 0.5, 0.75):
        t, done, eta = min(marks, key=lambda m: abs(m[0] - share * total))
        print(f"{config}: at {t:.1f} s of {total:.1f} s ({done} cases done) the ETA said {eta:.1f} s, "
              f"{total - t:.1f} s were left: {eta / (total - t):.2f}x")

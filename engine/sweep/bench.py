"""Sweep measurements for ``make bench``: 2 workers against 1, overhead, memory."""
from __future__ import annotations

import json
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
        mix = MIX.format(block_size=16, t_end=2.0, n_mu=5, n_gap=4, n_speed=16)  # 320 cases, 20 blocks
        _run(mix, 1, tmp)  # warm the compiled-code cache for the children below
        one = _run(mix, 1, tmp)
        two = _run(mix, 2, tmp)
        print(f"320-case mix (t_end 2 s, 20 blocks): 1 worker {one['wall_s']:.2f} s, 2 workers {two['wall_s']:.2f} s: "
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


if __name__ == "__main__":
    bench_sweep()

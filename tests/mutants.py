"""``make mutants``: does the suite catch realistic bugs?

Each mutation below is one small edit a tired developer could make (a sign, a coefficient, an
index, a dropped clause).  Each is applied alone to a fresh copy of the tracked files, with its
own compiled-code cache, and the tests named beside it are run there: the mutation is caught if
they fail.  The report lists every mutation and whether it was caught; the exit status is 0 only
if all were.  Not part of ``make test``: each mutant of a compiled kernel recompiles it (about a
minute).

Usage: ``python tests/mutants.py [NAME ...] [--list]`` (names as below; default all).
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


@dataclass(frozen=True)
class Mutation:
    name: str
    path: str  # relative to the repository
    old: str  # must occur exactly once in the file
    new: str
    tests: tuple[str, ...]  # pytest node ids or files that must catch it


MUTATIONS = (
    Mutation("lankarani-nikravesh-alpha", "engine/model/contact/hunt_crossley.py",
             "return 0.75 * (1.0 - e * e)", "return 0.75 * (1.0 - e)",
             ("tests/test_contact_laws.py",)),
    Mutation("onset-at-step-start", "engine/metrics/online.py",
             "        acc[A_ONSET_T] = t1\n", "        acc[A_ONSET_T] = t0\n",
             ("tests/test_onset.py",)),
    Mutation("settled-after-window-opened", "engine/metrics/classify.py",
             "((OUT[:, M_SETTLED] == 0.0) | ~(OUT[:, M_T_SETTLED_S] <= OUT[:, M_WIN_START_S]))",
             "(OUT[:, M_SETTLED] == 0.0)",
             ("tests/test_validity.py",)),
    Mutation("early-stop-kept-after-unsettling", "engine/metrics/online.py",
             "            if acc[A_STOP_T] < math.inf:\n", "            if False:\n",
             ("tests/test_validity.py::test_a_case_that_moves_on_within_its_early_window_runs_on_as_if_it_had_never_stopped",)),
    Mutation("loop-flag-starts-as-a-literal", "engine/core.py",
             "    landed = bool(False)  #", "    landed = False  #",
             ("tests/test_api.py::test_a_second_process_compiles_nothing_and_the_first_compiles_each_kernel_once",)),
    Mutation("inner-twin-keeps-its-wrappers", "engine/_jit.py",
             'INNER_OPTIONS = {"no_cpython_wrapper": True, "no_cfunc_wrapper": True}', "INNER_OPTIONS = {}",
             ("tests/test_jit.py", "tests/test_api.py::test_a_second_process_compiles_nothing_and_the_first_compiles_each_kernel_once")),
    Mutation("friction-sign", "engine/model/contact/forces.py",
             "f_t = mu * f_n * v_slip / math.sqrt(v_slip * v_slip + v_eps * v_eps)",
             "f_t = -mu * f_n * v_slip / math.sqrt(v_slip * v_slip + v_eps * v_eps)",
             ("tests/test_closed_forms.py",)),
    Mutation("rolling-radius-coefficient", "engine/model/stator/fixed.py",
             "np.sqrt(1.0 + 4.0 * stiffer * inertia", "np.sqrt(1.0 + 2.0 * stiffer * inertia",
             ("tests/test_closed_forms.py",)),
    Mutation("dry-whip-frequency-sign", "engine/model/stator/flexible.py",
             "return g.imag + m * g.real", "return g.imag - m * g.real",
             ("tests/test_dry_whip.py",)),
    Mutation("hold-ends-at-target", "engine/core.py",
             "    return t + hold\n", "    return t\n",
             ("tests/test_capture.py",)),
    Mutation("rkf45-coefficient", "engine/integrator/rkf45.py",
             "[1932.0 / 2197.0, -7200.0 / 2197.0", "[1933.0 / 2197.0, -7200.0 / 2197.0",
             ("tests/test_against_scipy.py",)),
    Mutation("motor-polynomial", "engine/model/motor.py",
             "_A3, _A2, _A1, _A0 = -0.002441, 0.177, -5.608, 290.65", "_A3, _A2, _A1, _A0 = -0.002441, 0.177, -5.68, 290.65",
             ("tests/test_capture.py",)),
    Mutation("coupled-mode-gyroscopics-sign", "engine/metrics/modes.py",
             "rotary = tilt_inertia * w * w - direction * spin * w", "rotary = tilt_inertia * w * w + direction * spin * w",
             ("tests/test_validity.py",)),
    Mutation("coupled-mode-tip-mass-dropped", "engine/metrics/modes.py",
             "translational = tip_mass * w * w", "translational = 0.0 * tip_mass * w * w",
             ("tests/test_validity.py",)),
    Mutation("impact-rate-decided-by-one-impact", "engine/metrics/classify.py",
             "impacts = OUT[:, M_WIN_IMPACT_RATE_HZ] - impact_rate_error_hz(OUT)", "impacts = OUT[:, M_WIN_IMPACT_RATE_HZ]",
             ("tests/test_rig.py",)),
    Mutation("still-ring-whirl-counted", "engine/metrics/classify.py",
             "moves = OUT[:, M_WIN_RING_AMP_MEAN_M] > RING_WHIRL_MIN_FRACTION * P[:, P_GAP_M]",
             "moves = OUT[:, M_WIN_RING_AMP_MEAN_M] >= 0.0", ("tests/test_rig.py",)),
    Mutation("shear-yield-not-von-mises", "engine/metrics/limits.py",
             "SHEAR_YIELD_FRACTION = 1.0 / math.sqrt(3.0)", "SHEAR_YIELD_FRACTION = 1.0", ("tests/test_rig.py",)),
    Mutation("controlled-drive-without-its-limit", "engine/model/motor.py",
             "    return min(max(demand, -limit), limit)\n", "    return demand\n", ("tests/test_rig.py",)),
    Mutation("support-fit-without-its-margin", "engine/calibration.py",
             "SUPPORT_DAMPING_MARGIN = 2.0", "SUPPORT_DAMPING_MARGIN = 1.5", ("tests/test_rig.py",)),
    Mutation("stop-on-an-unsteady-stretch", "engine/metrics/online.py",
             "    return one_way and acc[A_BEYOND_SHARE_HI] - acc[A_BEYOND_SHARE_LO] <= STEADY_SHARE_SPREAD\n",
             "    return True\n", ("tests/test_stop.py",)),
    Mutation("stop-against-its-window", "engine/metrics/online.py",
             "and (p[P_DRIVE] == DRIVE_MOTOR or _windows_agree(acc))", "and True", ("tests/test_stop.py",)),
    Mutation("stop-window-not-judged-whole", "engine/metrics/online.py",
             "    return frequency > case_mode_hz(p, abs(spin_hz), not whirl_hz > 0.0)\n", "    return True\n",
             ("tests/test_stop.py",)),
    Mutation("stopped-case-in-range", "engine/metrics/classify.py",
             " & ~stopped_beyond_model(OUT)", "", ("tests/test_stop.py",)),
    Mutation("wilson-centre", "engine/analysis.py",
             "centre = (p + z * z / (2 * n)) / (1 + z * z / n)", "centre = (p + z * z / n) / (1 + z * z / n)",
             ("tests/test_analysis.py",)),
    Mutation("greenwood-term", "engine/analysis.py",
             "events / (at_risk * (at_risk - events))", "events / (at_risk * at_risk)",
             ("tests/test_analysis.py",)),
    Mutation("unfinished-case-judged-on-its-window", "engine/metrics/classify.py",
             "penetration = np.where(status == OK, OUT[:, M_WIN_PEN_MAX_M], OUT[:, M_PEN_MAX_M])",
             "penetration = OUT[:, M_WIN_PEN_MAX_M]", ("tests/test_rules.py",)),
    Mutation("contact-pressure-dropped", "engine/metrics/limits.py",
             "force = np.where(OUT[:, M_FN_MAX_N] > 0.0, OUT[:, M_FN_MAX_N], 0.0)",
             "force = np.where(OUT[:, M_FN_MAX_N] > 0.0, 0.0, 0.0)", ("tests/test_rules.py",)),
    Mutation("ring-travel-unbounded", "engine/model/stator/flexible.py",
             'LIMITS = (("ring_travel", "ring_amp_max_m", "ring_travel_m"),)', "LIMITS = ()",
             ("tests/test_rules.py",)),
    Mutation("part-of-another-engine-proves-itself", "engine/io/parts.py",
             'reason = identity_mismatch(meta.get("engine"), manifest.get("engine"))', "reason = None",
             ("tests/test_damage.py::test_each_check_a_part_must_pass_to_prove_itself",)),
    Mutation("part-of-another-unit-proves-itself", "engine/io/parts.py",
             'if meta.get("unit") != unit_of(name) or meta.get("n_cases") != table.num_rows:',
             'if meta.get("n_cases") != table.num_rows:',
             ("tests/test_damage.py::test_each_check_a_part_must_pass_to_prove_itself",)),
    Mutation("row-hash-skips-a-column", "engine/io/parts.py",
             "for name, column, described in zip(table.column_names, table.columns, table.schema):",
             "for name, column, described in zip(table.column_names[1:], table.columns[1:], table.schema):",
             ("tests/test_damage.py",)),
)


def tracked_files() -> list[str]:
    listed = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True)
    return [line for line in listed.stdout.splitlines() if line and (ROOT / line).is_file()]


def make_copy(dest: Path, files: list[str]) -> None:
    for name in files:
        target = dest / name
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / name, target)


def apply(copy: Path, mutation: Mutation) -> None:
    path = copy / mutation.path
    text = path.read_text()
    count = text.count(mutation.old)
    if count != 1:
        raise SystemExit(f"mutation {mutation.name!r}: {mutation.path} holds its text {count} times, not once: "
                         "update the list to the code")
    path.write_text(text.replace(mutation.old, mutation.new))


def run(mutation: Mutation, files: list[str], python: str) -> tuple[bool, float, str]:
    """(caught, seconds, the last line pytest printed) for one mutation, in a copy of its own."""
    with tempfile.TemporaryDirectory(prefix=f"mutant-{mutation.name}-") as tmp:
        copy = Path(tmp)
        make_copy(copy, files)
        apply(copy, mutation)
        env = {**os.environ, "PYTHONPATH": str(copy), "NUMBA_CACHE_DIR": str(copy / ".numba-cache")}
        t0 = time.perf_counter()
        caught, last = verdict([python, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *mutation.tests],
                               copy, env, mutation.name)
        return caught, time.perf_counter() - t0, last


#: The most one mutant's tests may take, its loops recompiled included (a few minutes at most): a mutant
#: that makes a test hang is caught by this bound, if the test's own time limit (pyproject's pytest
#: ``timeout``) has not caught it first.
MUTANT_TIMEOUT_S = 1800.0


def verdict(command: list[str], cwd: Path, env: dict, name: str, timeout_s: float = MUTANT_TIMEOUT_S) -> tuple[bool, str]:
    """(caught, the last line it printed) of a mutant's test run ``command``: pytest's 1 ("tests failed")
    is caught, 0 survived, and a run past ``timeout_s`` (a test made to hang) is caught too; anything else
    (a collection error) says the mutation broke the copy, not that a test caught it."""
    try:
        done = subprocess.run(command, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout_s)
    except subprocess.TimeoutExpired:
        return True, f"timed out after {timeout_s:g} s: a test hung"
    lines = [line for line in done.stdout.splitlines() if line.strip()]
    if done.returncode not in (0, 1):
        raise SystemExit(f"mutation {name!r}: pytest exited {done.returncode}:\n{done.stdout[-2000:]}"
                         f"\n{done.stderr[-2000:]}")
    return done.returncode == 1, lines[-1] if lines else ""


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", help="mutations to run (default: all)")
    parser.add_argument("--list", action="store_true", help="list the mutations and exit")
    args = parser.parse_args(argv)
    known = {m.name: m for m in MUTATIONS}
    if args.list:
        for m in MUTATIONS:
            print(f"{m.name:30s} {m.path}  ->  {' '.join(m.tests)}")
        return 0
    unknown = [n for n in args.names if n not in known]
    if unknown:
        print(f"error: unknown mutation(s) {unknown}; known: {sorted(known)}", file=sys.stderr)
        return 2
    chosen = [known[n] for n in args.names] or list(MUTATIONS)
    files = tracked_files()
    survived = []
    for m in chosen:
        caught, seconds, last = run(m, files, sys.executable)
        print(f"{'caught  ' if caught else 'SURVIVED'} {m.name:30s} {seconds:6.1f} s  {last}", flush=True)
        if not caught:
            survived.append(m.name)
    print(f"{len(chosen) - len(survived)} of {len(chosen)} mutations caught"
          + (f"; survived: {', '.join(survived)}" if survived else ""))
    return 1 if survived else 0


if __name__ == "__main__":
    sys.exit(main())

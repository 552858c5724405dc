"""Boundary search: bisection on synthetic predicates, config checks, resume, and the physics."""
import textwrap

import numpy as np
import pandas as pd
import pytest

from engine.io.config import ConfigError, load_config
from engine.sweep import boundary as B


def synthetic(crossings_by_outer):
    """A predicate that is 'a' below the first crossing, 'b' between, 'a' above the second..."""

    def value(outer, x):
        return "ab"[int(np.searchsorted(crossings_by_outer[outer], x)) % 2]

    def evaluate(points):
        return [value(o, x) for o, x in points]

    return evaluate


def test_bisection_finds_single_and_double_crossings_to_the_tolerance():
    truth = {0: [0.1234], 1: [0.05, 0.31], 2: []}
    xs = np.linspace(0.0, 0.4, 9)
    brackets, counts = B.search(3, xs, 1e-3, synthetic(truth))
    found = {o: [(b.lo, b.hi) for b in brackets if b.outer == o] for o in truth}
    for o, xs_true in truth.items():
        assert len(found[o]) == len(xs_true)
        for (lo, hi), x in zip(found[o], xs_true):
            assert lo <= x <= hi and hi - lo <= 1e-3
    # 9 coarse points, then ceil(log2(0.05 / 1e-3)) = 6 halvings per crossing.
    assert counts == [9 + 6, 9 + 12, 9]


def test_a_third_value_inside_a_bracket_splits_it():
    def evaluate(points):
        return ["a" if x < 0.2 else "b" if x < 0.2125 else "c" for _, x in points]

    brackets, _ = B.search(1, [0.0, 0.4], 1e-3, evaluate)
    assert [(b.p_lo, b.p_hi) for b in brackets] == [("a", "b"), ("b", "c")]
    assert abs(brackets[0].hi - 0.2) <= 1e-3 and abs(brackets[1].hi - 0.2125) <= 1e-3


CONFIG = """
name = "bnd"
[solver]
t_end_s = 4.0
[[grid]]
name = "cs"
drive = "constant_speed"
[grid.axes]
speed_hz = [2.29, 4.0]
[boundary]
axis = "mu"
start = 0.0
stop = 0.3
coarse = 4
tolerance = 0.02
predicate = "backward"
"""


def write(tmp_path, text, name="bnd.toml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return load_config(path)


@pytest.mark.parametrize(
    "old, new, words",
    [
        ('axis = "mu"', 'axis = "speed_hz"', ["boundary.axis", "also a grid axis"]),
        ('axis = "mu"', 'axis = "mew"', ["boundary.axis", "mew"]),
        ("tolerance = 0.02", "tolerance = 0.5", ["boundary.tolerance", "0.5"]),
        ("coarse = 4", "coarse = 1", ["boundary.coarse", "1"]),
        ('predicate = "backward"', 'predicate = "sideways"', ["boundary.predicate", "sideways"]),
        ("stop = 0.3", "stop = -0.3", ["boundary", "stop"]),
        ("start = 0.0", "start = -0.2", ["boundary", "mu", "-0.2"]),
        ("coarse = 4", "coarse = 4\nstep = 2", ["boundary.step", "unknown key"]),
        ("coarse = 4", 'coarse = 4\nvalid_only = "yes"', ["boundary.valid_only", "true or false"]),
    ],
)
def test_bad_boundary_tables(tmp_path, old, new, words):
    with pytest.raises(ConfigError) as info:
        write(tmp_path, CONFIG.replace(old, new, 1))
    for word in words:
        assert word in str(info.value), str(info.value)


def test_boundary_search_resumes_and_keeps_every_case(tmp_path, monkeypatch):
    config = write(tmp_path, CONFIG)
    out = tmp_path / "out"
    reference, info = B.BoundarySearch(config, out=tmp_path / "ref", workers=2, progress=False).run()
    assert len(reference) >= 1 and set(reference["below"]) | set(reference["above"]) >= {"backward"}

    # Interrupt a second search after its second round, as a kill would.
    search = B.BoundarySearch(config, out=out, workers=2, progress=False)
    original = search._run
    calls = []

    def dying(P):
        if len(calls) == 2:
            raise KeyboardInterrupt
        calls.append(len(P))
        return original(P)

    monkeypatch.setattr(search, "_run", dying)
    with pytest.raises(KeyboardInterrupt):
        search.run()
    assert len(list((out / B.CASES_DIR).glob("part-*.parquet"))) == 2
    resumed, info2 = B.BoundarySearch(config, out=out, workers=2, progress=False).run()
    pd.testing.assert_frame_equal(resumed, reference)
    assert info2["computed"] == info["computed"] - sum(calls)  # nothing done twice
    cases = pd.read_parquet(out / B.CASES_DIR)
    assert len(cases) == info["computed"] and cases["_case_id"].is_unique
    assert len(pd.read_parquet(out)) == len(reference)  # reading the folder gives the crossings


def test_boundary_agrees_with_a_dense_grid_within_its_spacing(tmp_path):
    """The search's crossing lies where a dense scan of the same axis sees the change."""
    from engine import simulate

    config = write(tmp_path, CONFIG.replace("speed_hz = [2.29, 4.0]", "speed_hz = [2.29]"))
    crossings, info = B.BoundarySearch(config, out=tmp_path / "b", workers=2, progress=False).run()
    dense_mu = np.arange(0.0, 0.3001, 0.02)
    backward = [simulate(mu=m, speed_hz=2.29, t_end_s=4.0)["whirl_direction"] == "backward" for m in dense_mu]
    changes = [0.5 * (dense_mu[i] + dense_mu[i + 1]) for i in range(len(dense_mu) - 1) if backward[i] != backward[i + 1]]
    assert len(crossings) == len(changes) >= 1
    for est, dense in zip(sorted(crossings["estimate"]), changes):
        assert abs(est - dense) <= 0.02  # one dense spacing
    assert info["cases"] < len(dense_mu)


def test_a_valid_only_search_never_crosses_on_an_invalid_case(tmp_path):
    """Under Table 1's K_c = 1e6 the backward whirl at 2.29 Hz and 0.9 mm sinks past half the gap a
    little above its onset in mu.  Counting valid cells only, those cases are a value of their own:
    the search reports the turn to backward whirl between valid cells, and, as a crossing of its
    own, where validity ends; the plain search sees one backward side."""
    one_speed = CONFIG.replace("speed_hz = [2.29, 4.0]", "speed_hz = [2.29]")
    plain = write(tmp_path, one_speed)
    valid = write(tmp_path, one_speed.replace('predicate = "backward"', 'predicate = "backward"\nvalid_only = true'),
                  "valid.toml")
    assert valid.boundary.valid_only and not plain.boundary.valid_only
    crossed, _ = B.BoundarySearch(plain, out=tmp_path / "plain", workers=2, progress=False).run()
    counted, _ = B.BoundarySearch(valid, out=tmp_path / "valid", workers=2, progress=False).run()
    assert list(zip(crossed["below"], crossed["above"])) == [("not_backward", "backward")]
    assert list(zip(counted["below"], counted["above"])) == [("not_backward", "backward"), ("backward", B.INVALID)]
    assert counted["estimate"][0] == pytest.approx(crossed["estimate"][0], abs=0.02)  # the same turn
    # docs/boundaries.md quotes the turn's bracket: between mu 0.0875 and 0.1.
    assert (counted["lower"][0], counted["upper"][0]) == pytest.approx((0.0875, 0.1), abs=1e-12)
    cases = pd.read_parquet(tmp_path / "valid" / B.CASES_DIR).set_index("mu").sort_index()
    edge = counted.iloc[1]
    assert cases.loc[edge["lower"], "valid"] and not cases.loc[edge["upper"], "valid"]
    assert (cases.loc[edge["upper"]:, "invalid_reason"] == "penetration").all()  # beyond it, every case sinks in
    # Each crossing says whether its bracket's ends are valid: the plain search's turn lies where the
    # cases it rests on are what the valid-only one counts.
    for found, folder in ((crossed, "plain"), (counted, "valid")):
        ends = pd.read_parquet(tmp_path / folder / B.CASES_DIR).set_index("mu")["valid"]
        assert list(found["valid_below"]) == [bool(ends[v]) for v in found["lower"]]
        assert list(found["valid_above"]) == [bool(ends[v]) for v in found["upper"]]
        assert list(found["trusted"]) == list(found["valid_below"] & found["valid_above"])
    assert list(counted["trusted"]) == [True, False]  # the validity edge rests on an invalid case


def test_boundaries_from_two_starts_are_drawn_side_by_side(tmp_path):
    from engine import plots

    crossings = pd.DataFrame({
        "gap_mm": [0.9] * 4, "speed_hz": [2.0, 4.0, 2.0, 4.0], "initial": ["rest", "rest", "rolling", "rolling"],
        "crossing": [0] * 4, "axis": ["mu"] * 4, "lower": [0.1, 0.05, 0.01, 0.01], "upper": [0.11, 0.06, 0.02, 0.02],
        "estimate": [0.105, 0.055, 0.015, 0.015]})
    fig = plots.boundary_curves(crossings, "speed_hz", ["gap_mm", "initial"])
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert labels == ["gap (mm) = 0.9, initial = rest", "gap (mm) = 0.9, initial = rolling"]


def test_the_command_draws_the_boundary_over_a_sweeps_map_on_the_search_grid(tmp_path, monkeypatch):
    """``rubmap boundary --over``: the overlay gets the search's outer points, so a line can break
    where one of them has no crossing."""
    from engine import cli, plots
    from engine.sweep.run import run_sweep

    sweep = write(tmp_path, CONFIG.split("[boundary]")[0].replace('name = "bnd"', 'name = "map"')
                  .replace("speed_hz = [2.29, 4.0]", "speed_hz = [2.29, 4.0]\nmu = [0.0, 0.15, 0.3]"), "map.toml")
    run_sweep(sweep, out=tmp_path / "map", workers=2, progress=False)
    write(tmp_path, CONFIG)
    seen = {}
    drawn = plots.boundary_over_map

    def spy(*args, **kwargs):
        seen.update(kwargs)
        return drawn(*args, **kwargs)

    monkeypatch.setattr(plots, "boundary_over_map", spy)
    assert cli.main(["boundary", str(tmp_path / "bnd.toml"), "--out", str(tmp_path / "b"), "--workers", "2",
                     "--over", str(tmp_path / "map"), "--quiet"]) == 0
    assert list(seen["outer"]["speed_hz"]) == [2.29, 4.0] and seen["x_range"] == (0.0, 0.3)
    assert (tmp_path / "b" / "_figures" / "boundary_over_map.png").is_file()


def test_a_changed_boundary_config_refuses_to_mix_results(tmp_path):
    from engine.io.folder import FolderError

    out = tmp_path / "out"
    config = write(tmp_path, CONFIG.replace("speed_hz = [2.29, 4.0]", "speed_hz = [4.0]"))
    B.BoundarySearch(config, out=out, workers=2, progress=False).run()
    changed = write(tmp_path, CONFIG.replace("speed_hz = [2.29, 4.0]", "speed_hz = [4.0]").replace(
        "tolerance = 0.02", "tolerance = 0.01"), "changed.toml")
    with pytest.raises(FolderError, match="--force"):
        B.BoundarySearch(changed, out=out, workers=2, progress=False).run()
    crossings, info = B.BoundarySearch(changed, out=out, workers=2, progress=False, force=True).run()
    assert info["computed"] == info["cases"]  # started over


P_BACKWARD = """
name = "pb"
[solver]
t_end_s = 6.0
[ensemble]
replicas = 6
perturb_mm = 1e-6
[[grid]]
name = "cs"
[grid.axes]
speed_hz = [2.6]
[boundary]
axis = "mu"
start = 0.0
stop = 0.08
coarse = 3
tolerance = 0.01
predicate = "p_backward"
level = 0.5
"""


def test_a_boundary_on_a_probability_level_brackets_where_the_replicas_cross_it(tmp_path):
    from engine.analysis import onset_probability
    from engine.sweep.run import run_sweep

    config = write(tmp_path, P_BACKWARD)
    crossings, info = B.BoundarySearch(config, out=tmp_path / "b", workers=2, progress=False).run()
    assert len(crossings) >= 1 and info["cases"] % 6 == 0
    row = crossings.iloc[0]
    assert (row["below"], row["above"]) == ("p_backward < 0.5", "p_backward >= 0.5")
    # The same replicas, run as a sweep at the bracket's ends, give probabilities on either side.
    sweep = write(tmp_path, P_BACKWARD.split("[boundary]")[0].replace("speed_hz = [2.6]",
                  f"speed_hz = [2.6]\nmu = [{float(row['lower'])!r}, {float(row['upper'])!r}]"), "ends.toml")
    run_sweep(sweep, out=tmp_path / "ends", workers=2, progress=False)
    p = onset_probability(pd.read_parquet(tmp_path / "ends"), ["mu"]).set_index("mu")["p_backward"]
    assert p[float(row["lower"])] < 0.5 <= p[float(row["upper"])]


@pytest.mark.parametrize("old, new, key", [
    ('predicate = "p_backward"', 'predicate = "backward"', "boundary.level"),
    ("level = 0.5", "level = 1.5", "boundary.level"),
    ("replicas = 6", "replicas = 1", "boundary.predicate"),
])
def test_bad_probability_boundaries(tmp_path, old, new, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        write(tmp_path, P_BACKWARD.replace(old, new))

"""Sweep configs: strict validation that names the file, the key and the value."""
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from engine.io.config import ConfigError, load_config, resolve_config_path
from engine.model.params import NAMES
from engine.sweep.grid import expand

GOOD = """
name = "t"
block_size = 4
[fixed]
contact_model = "consistent"
[solver]
t_end_s = 0.5
[[grid]]
name = "cs"
drive = "constant_speed"
[grid.axes]
mu = { start = 0.0, stop = 0.2, num = 3 }
gap_mm = [0.9, 2.0]
speed_hz = { start = 1.0, stop = 10.0, num = 2, scale = "log" }
[[grid]]
name = "ru"
drive = "motor"
[grid.solver]
t_end_s = 0.3
[grid.axes]
mu = [0.1]
torque_scale = [0.1, 1.0]
"""


def write(tmp_path, text, name="c.toml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def test_good_config_expands_to_the_product_of_its_axes(tmp_path):
    config = load_config(write(tmp_path, GOOD))
    cases = expand(config)
    assert cases.n_cases == 3 * 2 * 2 + 2
    assert [b.n_cases for b in cases.blocks] == [4, 4, 4, 2]  # blocks never cross grids
    assert cases.P[:, NAMES.index("drive")].tolist() == [1.0] * 12 + [0.0] * 2
    assert sorted(set(cases.P[:12, NAMES.index("speed_hz")])) == pytest.approx([1.0, 10.0])  # log range ends
    assert sorted(set(cases.P[:12, NAMES.index("gap_m")])) == pytest.approx([0.9e-3, 2.0e-3])  # mm -> m
    assert len(set(cases.case_ids)) == cases.n_cases


def test_case_ids_are_stable_and_follow_the_settings(tmp_path):
    a = expand(load_config(write(tmp_path, GOOD)))
    b = expand(load_config(write(tmp_path, "# the same sweep, commented\n" + GOOD, "d.toml")))
    assert list(a.case_ids) == list(b.case_ids)
    c = expand(load_config(write(tmp_path, GOOD.replace("t_end_s = 0.5", "t_end_s = 0.6"), "e.toml")))
    assert a.case_ids[0] != c.case_ids[0]
    assert a.case_ids[-1] == c.case_ids[-1]  # the run-up grid has its own t_end


@pytest.mark.parametrize(
    "old, new, words",
    [
        ('name = "t"', 'name = "t"\nfrobnicate = 1', ["frobnicate", "unknown key"]),
        ("gap_mm = [0.9, 2.0]", "gap = [0.9, 2.0]", ["grid[0].axes.gap", "gap_m"]),
        ("gap_mm = [0.9, 2.0]", "gap_mm = [-0.9, 2.0]", ["grid[0].axes.gap_mm", "-0.9"]),
        ("gap_mm = [0.9, 2.0]", "gap_mm = []", ["grid[0].axes.gap_mm", "at least one"]),
        ("gap_mm = [0.9, 2.0]", 'gap_mm = ["wide"]', ["grid[0].axes.gap_mm", "wide"]),
        ("gap_mm = [0.9, 2.0]", "gap_mm = [0.9, nan]", ["grid[0].axes.gap_mm", "nan"]),
        ("mu = { start = 0.0, stop = 0.2, num = 3 }", "mu = { start = 0.0, stop = 0.2, num = 0 }", ["grid[0].axes.mu.num", "0"]),
        ("mu = { start = 0.0, stop = 0.2, num = 3 }", "mu = { start = 0.2, stop = 0.2, num = 3 }", ["grid[0].axes.mu", "empty range"]),
        ("mu = { start = 0.0, stop = 0.2, num = 3 }", "mu = { start = -0.1, stop = 0.2, num = 3 }", ["grid[0].axes.mu", "-0.1"]),
        ("mu = { start = 0.0, stop = 0.2, num = 3 }", "mu = { start = 0.0, stop = inf, num = 3 }", ["grid[0].axes.mu.stop", "inf"]),
        ("mu = { start = 0.0, stop = 0.2, num = 3 }", "mu = { start = 0.0, stop = 0.2, num = 3, step = 1 }", ["grid[0].axes.mu.step"]),
        ("torque_scale = [0.1, 1.0]", "torque_scale = [0.1, 1.0]\nspeed_hz = [2.0]", ["grid[1].axes.speed_hz", "motor", "ignores"]),
        ("gap_mm = [0.9, 2.0]", "gap_mm = [0.9, 2.0]\ntorque_scale = [1.0]", ["grid[0].axes.torque_scale", "ignores"]),
        ("t_end_s = 0.5", "t_end_s = -0.5", ["solver", "t_end_s", "-0.5"]),
        ("t_end_s = 0.5", "t_end = 0.5", ["solver.t_end", "unknown key"]),
        ('contact_model = "consistent"', 'contact_model = "magic"', ["contact_model", "magic"]),
        ('contact_model = "consistent"', "mu = 0.1", ["grid[0].axes.mu", "also given as fixed"]),
        ('drive = "motor"', 'drive = "diesel"', ["grid[1].drive", "diesel"]),
        ("block_size = 4", "block_size = 0", ["block_size", "0"]),
        ("block_size = 4", 'block_size = "4"', ["block_size", "'4'"]),
    ],
)
def test_bad_configs_name_the_file_the_key_and_the_value(tmp_path, old, new, words):
    assert old in GOOD
    path = write(tmp_path, GOOD.replace(old, new, 1))
    with pytest.raises(ConfigError) as info:
        expand(load_config(path))
    message = str(info.value)
    assert str(path) in message
    for word in words:
        assert word in message, message


def test_an_impossible_combination_is_caught_before_running(tmp_path):
    text = GOOD.replace('contact_model = "consistent"', "diverge_radius_m = 0.0015")
    with pytest.raises(ConfigError) as info:
        expand(load_config(write(tmp_path, text)))
    assert "diverge_radius_m" in str(info.value) and "gap_mm" in str(info.value)


def test_not_toml_at_all(tmp_path):
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(write(tmp_path, "name = \n"))


def test_bare_names_are_looked_up_in_sweeps():
    assert resolve_config_path("smoke").as_posix() == "sweeps/smoke.toml"
    assert resolve_config_path("friction.toml").as_posix() == "sweeps/friction.toml"
    with pytest.raises(FileNotFoundError, match="nonesuch"):
        resolve_config_path("nonesuch.toml")


def test_cli_exits_2_and_writes_nothing_on_a_bad_config(tmp_path):
    path = write(tmp_path, GOOD.replace("gap_mm = [0.9, 2.0]", "gap_mm = [-1.0]"))
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "engine", "sweep", str(path), "--out", str(out)],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert "gap_mm" in proc.stderr and "-1.0" in proc.stderr and str(path) in proc.stderr
    assert not out.exists()


def test_shipped_configs_are_valid():
    friction = expand(load_config("sweeps/friction.toml"))
    smoke = expand(load_config("sweeps/smoke.toml"))
    assert friction.n_cases >= 2000
    names = {g.name for g in load_config("sweeps/friction.toml").grids}
    assert names == {g.name for g in load_config("sweeps/smoke.toml").grids} == {"constant_speed", "runup_slow", "runup"}
    assert smoke.n_cases < 50


def test_every_shipped_config_keeps_the_name_it_gives_and_its_default_folder():
    """The name is the results folder: ``make sweep CONFIG=friction.toml`` writes results/friction."""
    import re
    from pathlib import Path

    from engine.sweep.run import output_dir

    for path in sorted(Path("sweeps").glob("*.toml")):
        written = re.search(r'^name = "([^"]+)"', path.read_text(), re.M).group(1)
        config = load_config(path)
        assert config.name == written, path
        assert output_dir(config, None) == (Path("results") / written).resolve()


INITIAL = GOOD.replace('[[grid]]\nname = "cs"', '''[initial.rolling_back]
radius_mm = 1.7
rolling = true
[initial.forward]
radius_mm = 0.95
whirl_ratio = 1.0
[[grid]]
name = "cs"''', 1).replace("gap_mm = [0.9, 2.0]", 'gap_mm = [0.9, 2.0]\ninitial = ["rest", "rolling_back", "forward"]', 1)


def test_initial_states_are_an_axis(tmp_path):
    import math

    config = load_config(write(tmp_path, INITIAL))
    cases = expand(config)
    assert cases.n_cases == 3 * 2 * 3 * 2 + 2
    x0 = cases.P[:, NAMES.index("x0_m")]
    vy0 = cases.P[:, NAMES.index("vy0_m_s")]
    speed = cases.P[:, NAMES.index("speed_hz")]
    # rest, rolling backward at 1.7 mm (psi' = -R_d Omega / R), forward synchronous at 0.95 mm
    assert set(np.round(x0[:12] * 1e3, 6)) == {0.0, 1.7, 0.95}
    rolling = np.isclose(x0, 1.7e-3)
    np.testing.assert_allclose(vy0[rolling], -0.05 * 2 * math.pi * speed[rolling])
    forward = np.isclose(x0, 0.95e-3)
    np.testing.assert_allclose(vy0[forward], 0.95e-3 * 2 * math.pi * speed[forward])


@pytest.mark.parametrize(
    "old, new, words",
    [
        ("rolling = true", "rolling = true\nwhirl_ratio = 1.0", ["initial.rolling_back", "exactly one"]),
        ("radius_mm = 1.7", "radius_mm = -1.7", ["initial.rolling_back.radius_mm", "-1.7"]),
        ("radius_mm = 1.7", "radius = 1.7", ["initial.rolling_back.radius", "unknown key"]),
        ('initial = ["rest", "rolling_back", "forward"]', 'initial = ["rest", "sideways"]', ["grid[0].axes.initial", "sideways"]),
        ("[initial.forward]", "[initial.rest]", ["initial.rest", "built in"]),
    ],
)
def test_bad_initial_states(tmp_path, old, new, words):
    assert old in INITIAL
    with pytest.raises(ConfigError) as info:
        load_config(write(tmp_path, INITIAL.replace(old, new, 1)))
    for word in words:
        assert word in str(info.value), str(info.value)


def test_the_rigid_rings_contact_stiffness_is_a_steel_line_contacts():
    """sweeps/rigid_ring.toml's K_c against the approach of two steel cylinders in line contact
    (Johnson, Contact Mechanics, 1985, chapter 4): the 100 x 40 mm disk in the 101.8 mm bore at 100 N."""
    import math

    E, nu, width, force = 200e9, 0.3, 0.040, 100.0
    r_disk, r_bore = 0.050, 0.0509
    relative = 1.0 / (1.0 / r_disk - 1.0 / r_bore)  # conformal: the bore's curvature subtracts
    e_star = E / (2 * (1 - nu**2))
    b = math.sqrt(4 * force * relative / (math.pi * width * e_star))
    approach = 2 * force / (math.pi * width) * (1 - nu**2) / E * (
        (math.log(4 * r_disk / b) - 0.5) + (math.log(4 * r_bore / b) - 0.5))
    stiffness = force / approach
    assert stiffness == pytest.approx(1.1e9, rel=0.05)  # the config comment's figure
    k_c = load_config("sweeps/rigid_ring.toml").grids[0].fixed["K_c"]
    assert 0.5 * stiffness <= k_c <= 2 * stiffness  # the rigid ring's K_c is of that order, not Table 1's 1e6

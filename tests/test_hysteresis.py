"""Hysteresis in speed: each step starts where the previous one ended, and the branches can differ."""
import math
import textwrap

import pandas as pd
import pytest

import engine
from engine.io.config import ConfigError, load_config
from engine.sweep.hysteresis import CARRIED, run_hysteresis

CONFIG = """
name = "hyst"
[solver]
t_end_s = 3.0
[[grid]]
name = "cs"
drive = "constant_speed"
[grid.axes]
mu = [0.02]
[hysteresis]
speed_hz = [2.29, 3.0, 4.5]
"""


def write(tmp_path, text):
    path = tmp_path / "hyst.toml"
    path.write_text(textwrap.dedent(text))
    return load_config(path)


@pytest.fixture(scope="module")
def chain(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("hyst")
    out, differ = run_hysteresis(write(tmp, CONFIG), out=tmp / "out", workers=1, progress=False)
    return pd.read_parquet(out).sort_values("step").reset_index(drop=True), differ


def test_the_down_sweep_starts_where_the_up_sweep_ended(chain):
    df, _ = chain
    assert list(df["branch"]) == ["up"] * 3 + ["down"] * 3
    assert list(df["speed_hz"]) == [2.29, 3.0, 4.5, 4.5, 3.0, 2.29]
    assert (df.loc[0, list(CARRIED)] == 0).all()  # the first step starts at rest
    last_up = df.iloc[2]
    params = {k: last_up[k] for k in ("mu", "speed_hz", *CARRIED)}
    _, traj = engine.simulate(**params, t_end_s=3.0, record=3.0)
    end = traj.iloc[-1]
    first_down = df.iloc[3]
    for name, column in (("x0_m", "x_m"), ("y0_m", "y_m"), ("vx0_m_s", "vx_m_s"), ("vy0_m_s", "vy_m_s"),
                         ("phi0_rad", "phi_rad"), ("phidot0_rad_s", "phi_dot_rad_s")):
        assert first_down[name] == pytest.approx(end[column], rel=1e-12, abs=1e-15), name
    assert first_down["theta0_rad"] == pytest.approx(math.fmod(end["theta_rad"], 2 * math.pi), rel=1e-12)
    assert (df.loc[1:, "initial"] == "carried").all()


def test_branches_differ_where_the_rotor_is_multistable(chain):
    df, differ = chain
    up = df[df["branch"] == "up"].set_index("speed_hz")["regime"]
    down = df[df["branch"] == "down"].set_index("speed_hz")["regime"]
    # mu = 0.02: from rest at 2.29 Hz the disk bounces forward; coming down from a backward
    # roll at higher speed, it is still rolling backward at 2.29 Hz.
    assert up[2.29] != "backward_rolling" and down[2.29] == "backward_rolling"
    assert 2.29 in set(differ["speed_hz"])


def test_bad_hysteresis_tables(tmp_path):
    with pytest.raises(ConfigError, match="speed_hz is the hysteresis axis"):
        run_hysteresis(write(tmp_path, CONFIG.replace("mu = [0.02]", "mu = [0.02]\nspeed_hz = [1.0]")), out=tmp_path / "o")
    with pytest.raises(ConfigError, match="hysteresis.speed_hz"):
        run_hysteresis(write(tmp_path, CONFIG.replace("speed_hz = [2.29, 3.0, 4.5]", "speed_hz = []")), out=tmp_path / "o")


def test_plot_shows_both_branches(chain, tmp_path):
    from engine.figures import hysteresis_figures

    df, _ = chain
    written = hysteresis_figures(df, tmp_path, "hyst", ("png",))
    assert len(written) == 1 and written[0].stat().st_size > 10_000

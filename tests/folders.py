"""What the output-folder tests share: a small sweep config, the command line in process, the one
error line a refused command prints, and a results folder read back for comparison."""
import textwrap

import pandas as pd

from engine import cli

#: Four constant-speed cases in two parts: a sweep of well under a second.
SMALL = """
name = "small"
block_size = 2
[solver]
t_end_s = 0.3
[[grid]]
name = "cs"
drive = "constant_speed"
[grid.axes]
mu = [0.0, 0.3]
speed_hz = [2.29, 5.0]
"""


def write(tmp_path, text=SMALL, name="small.toml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def run_cli(*argv):
    return cli.main([str(a) for a in argv])


def error_line(err: str) -> str:
    """The one error line a refused command prints (after its announcement line, if any)."""
    assert "Traceback" not in err, err
    errors = [line for line in err.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and err.rstrip().endswith(errors[0]), err
    return errors[0]


def frame(folder) -> pd.DataFrame:
    """A results folder's rows in a fixed order, without the run times (which differ run to run)."""
    return pd.read_parquet(folder).drop(columns=["_runtime_s"]).sort_values("_case_id").reset_index(drop=True)

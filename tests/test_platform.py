"""The same map on every machine, or an honest statement: each part records the numeric platform
its rows were computed on, ``status`` says where a folder's parts came from, and a run that adds a
part from another platform says what that means."""
from folders import run_cli, write

from engine.io import identity, parts


def test_each_part_records_its_platform_and_status_names_it(tmp_path, capsys):
    config = write(tmp_path)
    assert run_cli("sweep", config, "--out", tmp_path / "out", "--workers", "1") == 0
    capsys.readouterr()
    assert run_cli("status", tmp_path / "out") == 0
    here = identity.numeric_platform()["label"]
    assert f"computed on: {here} (2 files)" in capsys.readouterr().out.splitlines()


def test_a_part_from_another_platform_is_said_at_the_run_and_in_status(tmp_path, capsys, monkeypatch):
    """A resume on another machine (here: this one, said to be another) adds a part whose rows are
    valid and not bit-identical with the others': the run notes it once, status names both."""
    config = write(tmp_path)
    out = tmp_path / "out"
    assert run_cli("sweep", config, "--out", out, "--workers", "1") == 0
    sorted(out.glob("part-*.parquet"))[0].unlink()
    here = identity.numeric_platform()
    other = {**here, "label": "x86_64 with none of fma, avx2, avx512f, glibc 2.17"}
    monkeypatch.setattr(parts, "numeric_platform", lambda: other)
    capsys.readouterr()
    assert run_cli("sweep", config, "--out", out, "--workers", "1") == 0
    err = capsys.readouterr().err
    notes = [line for line in err.splitlines() if "numeric platforms are not bit-identical" in line]
    assert len(notes) == 1 and other["label"] in notes[0] and here["label"] in notes[0], err
    assert run_cli("status", out) == 0
    (line,) = [line for line in capsys.readouterr().out.splitlines() if line.startswith("computed on")]
    assert line.startswith("computed on 2 numeric platforms:") and f"{here['label']} (1 file)" in line
    assert f"{other['label']} (1 file)" in line and "docs/reliability.md" in line

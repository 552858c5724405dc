"""Every bad config is refused the same way: exit 2, the file and the key named, no traceback,
and nothing written (the default output folder lies in the test's working folder)."""
import os
import subprocess
import sys

import pytest

from engine import cli

from bad_configs import CORPUS, Bad

RUNS = [(bad, command) for bad in CORPUS for command in bad.commands]


def test_the_corpus_is_large_and_each_entry_named_once():
    assert len(CORPUS) >= 250  # docs/configs.md says "about 250"
    assert len({bad.id for bad in CORPUS}) == len(CORPUS)


def place(tmp_path, bad: Bad):
    path = tmp_path / "corpus.toml"
    if bad.as_folder:
        path.mkdir()
    elif bad.as_fifo:
        os.mkfifo(path)
    elif isinstance(bad.content, bytes):
        path.write_bytes(bad.content)
    else:
        path.write_text(bad.content)
    return path


def snapshot(folder):
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


@pytest.mark.parametrize("bad, command", RUNS, ids=[f"{b.id}-{c}" for b, c in RUNS])
def test_a_bad_config_is_refused_with_its_key_and_writes_nothing(tmp_path, monkeypatch, capsys, bad, command):
    monkeypatch.chdir(tmp_path)
    path = place(tmp_path, bad)
    before = snapshot(tmp_path)
    code = cli.main([command, str(path.name), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err
    error = [line for line in err.splitlines() if line.startswith("error: ")]
    assert len(error) == 1, err
    assert "corpus.toml" in error[0], error[0]
    assert bad.key in error[0], error[0]
    assert snapshot(tmp_path) == before


def test_the_command_line_refuses_a_bad_config_in_a_process_of_its_own(tmp_path):
    """The same through ``python -m engine``, for a few entries: one line on stderr, exit 2."""
    picks = [b for b in CORPUS if b.id in ("not-utf8", "name-dotdot", "fixed-negative", "grid-billion-cases",
                                           "boundary-tolerance-1e-300")]
    for bad in picks:
        path = place(tmp_path, bad)
        command = "boundary" if bad.id.startswith("boundary") else "sweep"
        proc = subprocess.run([sys.executable, "-m", "engine", command, str(path), "--dry-run"
                               if command == "sweep" else "--quiet"], cwd=tmp_path, capture_output=True, text=True,
                              timeout=120)
        assert proc.returncode == 2 and proc.stderr.startswith("error: ") and proc.stderr.count("\n") == 1, proc.stderr
        assert bad.key in proc.stderr
        assert sorted(p.name for p in tmp_path.iterdir()) == ["corpus.toml"]
        path.unlink()

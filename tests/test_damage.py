"""No way out of the folder, and a way back into a damaged one.

Links: whoever can write into a results folder must not be able to make the next run write,
truncate, append to or delete a file elsewhere, through a bookkeeping file, a part, the
``_figures`` folder or a figure.  Damage: a cut, corrupt or emptied list of parts is named as
the cause, and ``repair`` (or ``--force``) rebuilds it from the parts that prove themselves.
Every test drives the real commands and checks the files afterwards.
"""
import json
import math
import os
from pathlib import Path

import pandas as pd
import pytest

from engine.io import folder as F
from engine.io.names import FIGURES, LEDGER, LOCK, MANIFEST
from engine.io.parquet import METADATA_KEY
from engine.io.parts import content_sha256, prove_part
from engine.io.safedir import Dir
from engine.io.report import inspect_folder

from folders import SMALL, error_line, frame, run_cli
from folders import write as write_config

EIGHT = SMALL.replace("mu = [0.0, 0.3]", "mu = [0.0, 0.1, 0.2, 0.3]")  # 8 cases, 4 parts


def write(tmp_path, text=EIGHT, name="small.toml"):
    return write_config(tmp_path, text, name)




def listing(folder: Path) -> dict:
    """Every entry below ``folder`` (links as links) with its bytes or its target."""
    out = {}
    for p in sorted(folder.rglob("*")):
        key = str(p.relative_to(folder))
        out[key] = ("link", os.readlink(p)) if p.is_symlink() else p.read_bytes() if p.is_file() else "dir"
    return out






@pytest.fixture
def swept(tmp_path):
    """A finished 8-case sweep in ``out``, its config and its frame."""
    config = write(tmp_path)
    out = tmp_path / "out"
    assert run_cli("sweep", config, "--out", out, "--quiet") == 0
    return out, config, frame(out)


# --------------------------------------------------------------------------- links are never followed


@pytest.mark.parametrize("name", [LOCK, LEDGER, MANIFEST])
@pytest.mark.parametrize("dangling", [False, True])
def test_a_bookkeeping_file_that_is_a_link_is_refused_and_its_target_untouched(tmp_path, capsys, swept, name,
                                                                                  dangling):
    out, config, _ = swept
    victim = tmp_path / "elsewhere" / "important.txt"
    victim.parent.mkdir()
    if not dangling:
        victim.write_text("precious\n")
    (out / name).unlink(missing_ok=True)
    os.symlink(victim, out / name)
    before = listing(out)
    for extra in ([], ["--force"]):
        assert run_cli("sweep", config, "--out", out, "--quiet", *extra) == 2
        line = error_line(capsys.readouterr().err)
        assert name in line and "symbolic link" in line and str(victim) in line, line
    for command in ("status", "verify"):
        assert run_cli(command, out) == 1  # the engine's folder, tampered with: said, not followed
        assert f"{name}" in capsys.readouterr().out
    assert run_cli("repair", out) == 2
    assert name in error_line(capsys.readouterr().err)
    assert listing(out) == before
    assert victim.exists() != dangling  # a dangling link's target was not created ...
    if not dangling:
        assert victim.read_text() == "precious\n"  # ... nor a real one truncated, overwritten or appended to
    assert sorted(p.name for p in victim.parent.iterdir()) == ([] if dangling else ["important.txt"])


@pytest.mark.parametrize("name", [LOCK, LEDGER, MANIFEST])
def test_a_bookkeeping_name_that_is_a_folder_or_fifo_is_refused(tmp_path, capsys, swept, name):
    out, config, _ = swept
    for kind in ("folder", "FIFO"):
        (out / name).unlink(missing_ok=True)
        os.mkdir(out / name) if kind == "folder" else os.mkfifo(out / name)
        assert run_cli("sweep", config, "--out", out, "--quiet", "--force") == 2  # refused, and no hang on the FIFO
        line = error_line(capsys.readouterr().err)
        assert name in line and kind in line, line
        os.rmdir(out / name) if kind == "folder" else os.unlink(out / name)


def test_a_figures_folder_or_figure_that_is_a_link_is_not_written_through(tmp_path, capsys, swept):
    out, _, _ = swept
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    os.symlink(elsewhere, out / FIGURES)
    assert run_cli("plot", out) == 2
    assert "_figures" in error_line(capsys.readouterr().err)
    assert list(elsewhere.iterdir()) == []
    (out / FIGURES).unlink()
    (out / FIGURES).mkdir()
    victim = elsewhere / "notes.txt"
    victim.write_text("precious\n")
    os.symlink(victim, out / FIGURES / "map_cs_regimes_mu_speed_hz.png")
    assert run_cli("plot", out, "--x", "mu", "--y", "speed_hz", "--grid", "cs") == 2
    assert "symbolic link" in error_line(capsys.readouterr().err)
    assert victim.read_text() == "precious\n"


def test_a_part_replaced_by_a_link_is_refused_not_deleted(tmp_path, capsys, swept):
    out, config, _ = swept
    victim = tmp_path / "victim.parquet"
    victim.write_bytes(b"not ours")
    (out / "part-00001.parquet").unlink()
    os.symlink(victim, out / "part-00001.parquet")
    for extra in ([], ["--force"]):
        assert run_cli("sweep", config, "--out", out, "--quiet", *extra) == 2
        line = error_line(capsys.readouterr().err)
        assert "part-00001.parquet" in line and "symbolic link" in line
    assert (out / "part-00001.parquet").is_symlink() and victim.read_bytes() == b"not ours"


def test_a_folder_swapped_for_a_link_during_a_run_keeps_the_writes_in_the_original(tmp_path):
    """The run holds its folder by descriptor: moving it away and planting a link in its place
    does not send the remaining parts, the list or the manifest through the link."""
    from engine.io.config import load_config
    from engine.sweep import run as R

    config = load_config(write(tmp_path))
    out = tmp_path / "out"
    moved = tmp_path / "moved"
    target = tmp_path / "target"
    target.mkdir()
    real_commit = R.commit_block
    calls = []

    def swap_after_first(folder, table, summary, digest):
        entry = real_commit(folder, table, summary, digest)
        if not calls:
            os.rename(out, moved)
            os.symlink(target, out)
        calls.append(entry)
        return entry

    R.commit_block = swap_after_first
    try:
        R.run_sweep(config, out=out, workers=1, progress=False)
    finally:
        R.commit_block = real_commit
    assert list(target.iterdir()) == []
    assert inspect_folder(moved).complete


# --------------------------------------------------------------------------- a damaged list


def _lines(out):
    return (out / LEDGER).read_bytes().splitlines(keepends=True)


DAMAGE = {
    "cut-last-line": lambda lines: b"".join(lines[:-1]) + lines[-1][:30],
    "corrupt-middle-line": lambda lines: b"".join(lines[:1] + [b'{"file": "part-0\n'] + lines[2:]),
    "emptied": lambda lines: b"",
    "deleted": None,
}


@pytest.mark.parametrize("damage", list(DAMAGE))
def test_a_damaged_list_is_named_and_repair_keeps_every_part_that_proves_itself(tmp_path, capsys, swept, damage):
    out, config, reference = swept
    entries_before = {json.loads(line)["file"]: json.loads(line) for line in _lines(out)}
    if DAMAGE[damage] is None:
        (out / LEDGER).unlink()
    else:
        (out / LEDGER).write_bytes(DAMAGE[damage](_lines(out)))
    parts_before = {p.name: p.read_bytes() for p in out.glob("part-*")}

    assert run_cli("sweep", config, "--out", out, "--quiet") == 2
    line = error_line(capsys.readouterr().err)
    assert f"{LEDGER}, the list of this folder's parts, is damaged" in line, line
    assert f"rubmap repair {out}" in line and "not this engine's output" not in line
    for command in ("status", "verify"):
        assert run_cli(command, out) == 1  # damaged, the engine's own: not 2
        text = capsys.readouterr().out
        assert "damaged: " in text and f"rubmap repair {out}" in text, text
        assert f"reads {len(parts_before)} file(s) here" in text  # what pandas reads, said as it is

    assert run_cli("repair", out) == 0
    said = capsys.readouterr().out
    assert "part(s) listed again from their own metadata" in said
    rebuilt = {json.loads(line)["file"]: json.loads(line) for line in _lines(out)}
    assert rebuilt == entries_before  # each entry rebuilt exactly as it was written
    assert {p.name: p.read_bytes() for p in out.glob("part-*")} == parts_before  # nothing rewritten or removed
    assert run_cli("verify", out) == 0
    again = run_cli("sweep", config, "--out", out, "--quiet")
    assert again == 0 and "0 computed" in capsys.readouterr().out
    pd.testing.assert_frame_equal(frame(out), reference)


def test_force_on_a_damaged_list_rebuilds_it_then_starts_over(tmp_path, capsys, swept):
    out, config, reference = swept
    (out / LEDGER).write_bytes(b"")
    assert run_cli("sweep", config, "--out", out, "--quiet", "--force") == 0
    err = capsys.readouterr().err
    assert "--force: rebuilt the list" in err and "--force: removed 4 listed file(s)" in err
    assert "8 computed" in capsys.readouterr().out or inspect_folder(out).complete
    pd.testing.assert_frame_equal(frame(out), reference)


def test_repair_leaves_alone_what_does_not_prove_itself_and_says_so(tmp_path, capsys, swept):
    out, config, _ = swept
    (out / LEDGER).write_bytes(b"")
    import pyarrow.parquet as pq

    data = (out / "part-00002.parquet").read_bytes()
    chunk = pq.read_metadata(out / "part-00002.parquet").row_group(0).column(pq.read_schema(
        out / "part-00002.parquet").get_field_index("mu"))
    flipped = bytearray(data)
    flipped[chunk.data_page_offset + chunk.total_compressed_size - 2] ^= 0x10  # the end of mu's data page
    (out / "part-00002.parquet").write_bytes(bytes(flipped))
    (out / "part-00007.parquet").write_bytes(b"another tool's")
    before = {p.name: p.read_bytes() for p in out.glob("part-*")}
    assert run_cli("sweep", config, "--out", out, "--quiet", "--force") == 2
    line = error_line(capsys.readouterr().err)
    assert "not this engine's output" in line and "part-0000" in line
    assert run_cli("repair", out) == 1
    said = capsys.readouterr().out
    assert "3 part(s) listed again" in said
    assert "left alone: part-00002.parquet: " in said
    assert "left alone: part-00007.parquet" in said
    assert {p.name: p.read_bytes() for p in out.glob("part-*")} == before  # nothing deleted
    assert sorted(json.loads(line)["file"] for line in _lines(out)) == ["part-00000.parquet", "part-00001.parquet",
                                                                         "part-00003.parquet"]


def test_a_part_of_another_config_or_engine_does_not_prove_itself(tmp_path, capsys, swept):
    out, config, _ = swept
    other = tmp_path / "other"
    assert run_cli("sweep", write(tmp_path, EIGHT.replace("mu = [0.0, 0.1, 0.2, 0.3]", "mu = [0.0, 0.1, 0.2, 0.4]"),
                                  "other.toml"), "--out", other, "--quiet") == 0
    kept = [line for line in _lines(out) if json.loads(line)["file"] != "part-00003.parquet"]
    (out / LEDGER).write_bytes(b"".join(kept))  # part 3's entry lost ...
    (out / "part-00003.parquet").write_bytes((other / "part-00003.parquet").read_bytes())  # ... and it replaced
    assert run_cli("repair", out) == 1
    said = capsys.readouterr().out
    assert "left alone: part-00003.parquet: its metadata says fingerprint" in said


def test_a_lost_manifest_is_written_anew_from_the_config(tmp_path, capsys, swept):
    out, config, reference = swept
    manifest = json.loads((out / MANIFEST).read_text())
    (out / MANIFEST).write_text((out / MANIFEST).read_text()[:50])
    (out / LEDGER).write_bytes(b"")
    assert run_cli("sweep", config, "--out", out, "--quiet") == 2
    assert f"rubmap repair {out} --config CONFIG" in error_line(capsys.readouterr().err)
    assert run_cli("repair", out) == 2
    assert "--config" in error_line(capsys.readouterr().err)
    wrong = write(tmp_path, EIGHT.replace("t_end_s = 0.3", "t_end_s = 0.4"), "wrong.toml")
    assert run_cli("repair", out, "--config", wrong) == 2
    assert "no part proves itself" in error_line(capsys.readouterr().err)
    assert run_cli("repair", out, "--config", config) == 0
    rebuilt = json.loads((out / MANIFEST).read_text())
    for key in ("kind", "config_text", "config_sha256", "fingerprint", "n_cases", "engine", "columns", "status_counts"):
        assert rebuilt[key] == manifest[key], key
    capsys.readouterr()
    assert run_cli("status", out) == 0  # every case is there: complete, as the run that wrote them left it
    assert f"complete: 8 of 8 cases in {len(_lines(out))} files, finished {rebuilt['finished_utc']}" in capsys.readouterr().out
    assert run_cli("sweep", config, "--out", out, "--quiet") == 0
    assert "0 computed" in capsys.readouterr().out
    pd.testing.assert_frame_equal(frame(out), reference)
    assert run_cli("verify", out) == 0


def test_a_manifest_written_anew_vouches_for_no_part_another_engine_computed(capsys, swept):
    """The manifest is lost and the list is whole, but the parts are another engine's: repair with the
    right config writes no manifest of this engine over them (a rerun would then resume another
    engine's rows), and says why in one line."""
    out, config, _ = swept
    for part in sorted(out.glob("part-*.parquet")):
        _engine_of_another(part)
    (out / MANIFEST).unlink()
    assert run_cli("status", out) == 1
    said = capsys.readouterr().out
    assert "its manifest missing" in said and f"`rubmap repair {out} --config CONFIG` (the config it was run" in said
    assert run_cli("repair", out, "--config", config) == 2
    err = error_line(capsys.readouterr().err)
    assert "no part proves itself" in err and "written by another engine (source fingerprint feedfacefeedface" in err
    assert not (out / MANIFEST).exists()


def test_repair_refuses_a_folder_a_run_holds(tmp_path, capsys, swept):
    out, _, _ = swept
    with F.OutputFolder(out, "sweep", json.loads((out / MANIFEST).read_text())):
        assert run_cli("repair", out) == 2
        assert "in use by another run" in error_line(capsys.readouterr().err)


def test_status_of_a_folder_that_is_not_the_engines_is_exit_2(tmp_path, capsys):
    (tmp_path / "x").mkdir()
    (tmp_path / "x" / "part-00000.parquet").write_bytes(b"x")
    assert run_cli("status", tmp_path / "x") == 2
    assert "not a folder this engine wrote" in error_line(capsys.readouterr().err)


def test_a_part_holds_the_config_hash_not_its_text(tmp_path, swept):
    import pyarrow.parquet as pq

    out, config, _ = swept
    manifest = json.loads((out / MANIFEST).read_text())
    meta = json.loads(pq.read_metadata(out / "part-00000.parquet").metadata[METADATA_KEY])
    assert "config_text" not in meta and manifest["config_text"] == config.read_text()
    import hashlib

    assert meta["config_sha256"] == hashlib.sha256(config.read_bytes()).hexdigest() == manifest["config_sha256"]
    assert meta["command"] == "sweep" and meta["unit"] == 0 and meta["n_cases"] == 2


def _same(a, b) -> bool:
    return a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b))


def _another(value, kind=None):
    """A value of the same kind as ``value`` and unlike it (None or NaN: a value of the column's type
    ``kind`` where there was none; a parameter the case never reads is null in every row)."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        import pyarrow as pa

        if kind is not None and pa.types.is_string(kind):
            return "x"
        if kind is not None and pa.types.is_boolean(kind):
            return True
        return 1.0
    if isinstance(value, bool):
        return not value
    if isinstance(value, str):
        return value + "x"
    return value * 2 + 1


def test_the_rows_hash_sees_every_value_of_every_column(swept):
    """A page header the CRC leaves unchecked can decode to other values in any column: the rows'
    hash must change when any one value of any column does (and when a column's type does)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    out, _, _ = swept
    table = pq.read_table(out / "part-00001.parquet")
    sealed = content_sha256(table)
    for i, name in enumerate(table.column_names):
        column = table.column(i)
        values = column.to_pylist()
        other = [v for v in values if not _same(v, values[0])]
        plain = column.type.value_type if pa.types.is_dictionary(column.type) else column.type
        changed = other[0] if other else _another(values[0], plain)
        altered = pa.array([changed] + values[1:], type=plain)
        if pa.types.is_dictionary(column.type):
            altered = altered.dictionary_encode().cast(column.type)
        # The column's own field, type and metadata and all: only its values differ.
        assert altered.type == column.type
        assert content_sha256(table.set_column(i, table.schema.field(i), altered)) != sealed, name
    assert content_sha256(table.rename_columns([f"{n}_" for n in table.column_names])) != sealed


def test_no_bit_flip_makes_a_part_prove_other_rows(tmp_path, swept):
    """Wherever a bit flips in a part, it either fails to prove itself or proves the rows it was
    written with: the page CRCs leave the page headers unchecked, the rows' hash does not."""
    import random

    import pyarrow.parquet as pq

    out, _, _ = swept
    manifest = json.loads((out / MANIFEST).read_text())
    pristine = (out / "part-00001.parquet").read_bytes()
    rows = pq.read_table(out / "part-00001.parquet").to_pandas()
    rng = random.Random(11)
    outcomes = {"refused": 0, "same rows": 0}
    for _ in range(300):
        data = bytearray(pristine)
        bit = rng.randrange(8 * len(data))
        data[bit // 8] ^= 1 << (bit % 8)
        (out / "part-00001.parquet").write_bytes(bytes(data))
        with Dir.open(out) as folder:
            entry, why = prove_part(folder, "part-00001.parquet", manifest)
        if entry is None:
            outcomes["refused"] += 1
        else:
            pd.testing.assert_frame_equal(pq.read_table(out / "part-00001.parquet").to_pandas(), rows)
            outcomes["same rows"] += 1
    assert outcomes["refused"] > 150, outcomes  # most flips land in the pages or the footer and are caught


@pytest.mark.parametrize("command", ["boundary", "hysteresis"])
def test_repair_rebuilds_the_lists_of_the_other_commands_too(tmp_path, capsys, command):
    from bad_configs import BOUNDARY, HYSTERESIS

    config = write(tmp_path, BOUNDARY if command == "boundary" else HYSTERESIS, f"{command}.toml")
    out = tmp_path / "out"
    assert run_cli(command, config, "--out", out, "--quiet") == 0
    entries = {json.loads(line)["file"]: json.loads(line) for line in _lines(out)}
    assert len(entries) >= (2 if command == "boundary" else 1)  # boundary: rounds in _cases/ and crossings
    (out / LEDGER).write_bytes(b"")
    capsys.readouterr()
    assert run_cli(command, config, "--out", out, "--quiet") == 2
    assert "is damaged (it is empty)" in error_line(capsys.readouterr().err)
    assert run_cli("repair", out) == 0
    assert {json.loads(line)["file"]: json.loads(line) for line in _lines(out)} == entries
    assert run_cli("verify", out) == 0


def test_force_starts_over_where_both_the_manifest_and_the_list_are_lost(tmp_path, capsys, swept):
    """The parts prove themselves against this run's own config and engine, so --force may remove
    them; anything that does not prove itself would still be refused."""
    out, config, reference = swept
    (out / MANIFEST).unlink()
    (out / LEDGER).unlink()
    assert run_cli("sweep", config, "--out", out, "--quiet") == 2
    assert "--config CONFIG" in error_line(capsys.readouterr().err)
    assert run_cli("sweep", config, "--out", out, "--quiet", "--force") == 0
    assert "--force: removed 4 listed file(s)" in capsys.readouterr().err
    pd.testing.assert_frame_equal(frame(out), reference)


def test_the_rows_hash_sees_pandas_reading_and_each_columns_unit(swept):
    """The footer's key-value metadata has no CRC: a bit flipped in pandas' reading of the flag
    columns (boolean -> object) or in a column's unit gives the same values and another DataFrame,
    or another unit, so the rows' hash covers both (a flip there once passed the random test's
    check of the DataFrame read back)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    out, _, _ = swept
    table = pq.read_table(out / "part-00001.parquet")
    sealed = content_sha256(table)
    meta = table.schema.metadata
    other_reading = meta[b"pandas"].replace(b'"numpy_type": "boolean"', b'"numpy_type": "object"', 1)
    assert other_reading != meta[b"pandas"]
    assert content_sha256(table.replace_schema_metadata({**meta, b"pandas": other_reading})) != sealed
    i = table.column_names.index("gap_m")
    field = table.schema.field(i)
    renamed = table.schema.set(i, field.with_metadata({**field.metadata, b"unit": b"mm"}))
    assert content_sha256(pa.Table.from_arrays(table.columns, schema=renamed)) != sealed


# --------------------------------------------------------------------------- each check a part must pass


def _rewrite(path: Path, meta=None, column=None, own_metadata=True) -> None:
    """Write part ``path`` again with CRCs on its pages, its own metadata changed by ``meta`` (a dict
    of keys to set), one float column's first value changed (``column``), or its metadata gone."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from engine.io.parts import table_bytes

    table = pq.read_table(path)
    recorded = json.loads(table.schema.metadata[METADATA_KEY])
    recorded.update(meta or {})
    schema_meta = dict(table.schema.metadata)
    if own_metadata:
        schema_meta[METADATA_KEY] = json.dumps(recorded).encode()
    else:
        del schema_meta[METADATA_KEY]
    if column is not None:
        i = table.column_names.index(column)
        values = table.column(i).to_numpy().copy()
        values[0] = values[0] * 2.0 + 1.0
        table = table.set_column(i, table.schema.field(i), pa.array(values, type=table.schema.field(i).type))
    path.write_bytes(table_bytes(table.replace_schema_metadata(schema_meta)))


def _flip_a_page_byte(path: Path) -> None:
    """Flip the last byte of a plain float column's page: inside its data, which its CRC covers."""
    import pyarrow.parquet as pq

    meta = pq.ParquetFile(path).metadata.row_group(0)
    chunk = next(meta.column(i) for i in range(meta.num_columns)
                 if meta.column(i).physical_type == "DOUBLE" and not meta.column(i).has_dictionary_page)
    data = bytearray(path.read_bytes())
    data[chunk.data_page_offset + chunk.total_compressed_size - 1] ^= 0x01
    path.write_bytes(bytes(data))


def _engine_of_another(path: Path) -> None:
    import pyarrow.parquet as pq

    engine = json.loads(pq.read_table(path).schema.metadata[METADATA_KEY])["engine"]
    _rewrite(path, meta={"engine": {**engine, "fingerprint": "feedfacefeedface"}})


def _a_link(path: Path) -> None:
    copy = path.with_name("copy.bin")
    copy.write_bytes(path.read_bytes())
    path.unlink()
    os.symlink(copy, path)


@pytest.mark.parametrize("damage, why", [
    (None, ""),
    (_a_link, "not a regular file"),
    (_flip_a_page_byte, "does not read whole as Parquet"),
    (lambda path: _rewrite(path, own_metadata=False), "has no rubmap metadata"),
    (lambda path: _rewrite(path, meta={"command": "boundary"}), "its metadata says command 'boundary'"),
    (lambda path: _rewrite(path, meta={"fingerprint": "0" * 16}), "its metadata says fingerprint"),
    (lambda path: _rewrite(path, meta={"config_sha256": "0" * 64}), "its metadata says config_sha256"),
    (_engine_of_another, "written by another engine (source fingerprint feedfacefeedface"),
    (lambda path: _rewrite(path, meta={"unit": 3}), "its metadata's unit 3 or row count does not fit"),
    (lambda path: _rewrite(path, meta={"n_cases": 3}), "or row count does not fit its name and table"),
    (lambda path: _rewrite(path, column="win_amp_max_m"), "has rows that differ from the ones it was written with"),
])
def test_each_check_a_part_must_pass_to_prove_itself(swept, damage, why):
    """One deterministic damage per check of ``prove_part``, every other check passing: dropping any
    one check lets its damaged part prove itself, and this test names which."""
    out, _, _ = swept
    name = "part-00001.parquet"
    (out / LEDGER).write_bytes(b"".join(line for line in _lines(out) if json.loads(line)["file"] != name))
    if damage is not None:
        damage(out / name)
    manifest = json.loads((out / MANIFEST).read_text())
    with Dir.open(out) as folder:
        entry, said = prove_part(folder, name, manifest)
    if damage is None:
        assert entry is not None and entry["file"] == name and said == ""
    else:
        assert entry is None and why in said, said


def test_a_refused_file_is_named_with_its_reason_as_the_proof_gave_it():
    """The refusal quotes why a file does not prove itself as ``prove_part`` said it (once read
    "it its metadata says ...")."""
    from pathlib import Path

    from engine.io.folder import FolderError
    from engine.io.rebuild import refuse_foreign

    why = "its metadata says fingerprint 'aaaa', the folder 'bbbb'"
    with pytest.raises(FolderError) as refused:
        refuse_foreign(Path("/m"), [("part-00001.parquet", why)])
    assert f"holds 'part-00001.parquet', which is not this engine's output ({why}; 1 such file(s))" in str(refused.value)


@pytest.mark.parametrize("where", ["a listed part", "an extra file"])
def test_status_names_a_link_pandas_would_follow(tmp_path, capsys, swept, where):
    """pandas follows a link in the folder (and reads what it points at, here rows from outside);
    the engine follows none, but says what pandas reads, the link named with where it points."""
    out, _, _ = swept
    outside = tmp_path / "outside.parquet"
    first = sorted(out.glob("part-*.parquet"))[0]
    outside.write_bytes(first.read_bytes())
    name = first.name if where == "a listed part" else "extra.parquet"
    if where == "a listed part":
        first.unlink()
    os.symlink(outside, out / name)
    n_files = len(list(out.glob("*.parquet")))
    assert len(pd.read_parquet(out)) > 0  # pandas reads through it
    capsys.readouterr()
    assert run_cli("status", out) == 1
    said = capsys.readouterr().out
    assert (f"pandas.read_parquet({str(out)!r}) reads {n_files} file(s) here, of which 1 not whole listed part(s) "
            f"({name}, a symbolic link (to {str(outside)!r}), which pandas follows)") in said, said
    assert f"checksums: not checked (`rubmap verify {out}` hashes every listed file)" in said

"""``make mutants`` stays applicable: each mutation's text is still in its file, once, and the
tests named to catch it exist.  (Whether they catch it is ``make mutants``' own run.)"""
import pytest

from mutants import MUTATIONS, ROOT


@pytest.mark.parametrize("mutation", MUTATIONS, ids=[m.name for m in MUTATIONS])
def test_each_mutation_still_applies(mutation):
    assert (ROOT / mutation.path).read_text().count(mutation.old) == 1, mutation.name
    for test in mutation.tests:
        assert (ROOT / test.split("::")[0]).is_file(), test


def test_a_mutant_whose_tests_hang_is_caught_by_its_time_limit(tmp_path):
    import sys

    from mutants import verdict

    caught, last = verdict([sys.executable, "-c", "import time; time.sleep(60)"], tmp_path, {}, "hang", timeout_s=1.0)
    assert caught and "timed out after 1 s" in last
    assert verdict([sys.executable, "-c", "print('1 passed')"], tmp_path, {}, "fine", timeout_s=30.0) == (False, "1 passed")


def test_a_test_that_hangs_ends_the_suite_with_a_clear_failure(tmp_path):
    """The project's pytest settings give every test a time limit: one stuck in a loop (here, a sleep)
    fails the run, naming the test, instead of hanging it."""
    import pathlib
    import subprocess
    import sys
    import time

    (tmp_path / "test_hang.py").write_text("import time\n\ndef test_stuck():\n    time.sleep(120)\n")
    root = pathlib.Path(__file__).resolve().parents[1]
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-c", str(root / "pyproject.toml"),
                           "-o", "timeout=2", "--rootdir", str(tmp_path), str(tmp_path / "test_hang.py")],
                          capture_output=True, text=True, timeout=100)
    assert done.returncode != 0 and time.perf_counter() - start < 60
    assert "Timeout" in done.stdout + done.stderr and "test_stuck" in done.stdout + done.stderr

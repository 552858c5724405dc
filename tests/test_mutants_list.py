"""``make mutants`` stays applicable: each mutation's text is still in its file, once, and the
tests named to catch it exist.  (Whether they catch it is ``make mutants``' own run.)"""
import pytest

from mutants import MUTATIONS, ROOT


@pytest.mark.parametrize("mutation", MUTATIONS, ids=[m.name for m in MUTATIONS])
def test_each_mutation_still_applies(mutation):
    assert (ROOT / mutation.path).read_text().count(mutation.old) == 1, mutation.name
    for test in mutation.tests:
        assert (ROOT / test.split("::")[0]).is_file(), test

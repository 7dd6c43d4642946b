"""The order in which pytest-xdist hands out the test files (tests/conftest.py): the
longest first, as listed, then the rest by their number of tests; a file's tests in
their own order."""
from __future__ import annotations

from types import SimpleNamespace

from tests.conftest import LONGEST_FIRST, ROOT, _longest_first


def test_every_file_of_the_longest_first_list_exists():
    """A renamed or removed file would silently drop out of the order."""
    missing = [name for name in LONGEST_FIRST if not (ROOT / name).is_file()]
    assert not missing, missing


def test_the_longest_files_come_first_then_the_rest_by_their_number_of_tests():
    def items(name: str, n: int) -> list:
        return [SimpleNamespace(path=ROOT / name, name=f"{name}::{k}") for k in range(n)]
    few, many = items("tests/subpilot/test_few.py", 1), items("tests/subpilot/test_many.py", 3)
    first, second = items(LONGEST_FIRST[0], 2), items(LONGEST_FIRST[1], 4)
    collected = [*few, *second, *many, *first]
    _longest_first(collected)
    assert [i.name for i in collected] == [i.name for i in (*first, *second, *many, *few)]

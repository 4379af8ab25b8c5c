"""File names made from design names (docs/design.md §4)."""

import pytest

from planner.formats.names import file_stem


@pytest.mark.parametrize(
    "name, stem",
    [("boat", "boat"), ("my boat/2", "my_boat_2"), ("..hidden.", "hidden"), ("Öl", "l"), ("???", "design"), ("a.b-c_d", "a.b-c_d")],
)
def test_file_stem(name, stem):
    assert file_stem(name) == stem

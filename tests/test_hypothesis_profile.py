"""The hypothesis profile of the test suite: same examples on every machine, no database."""

import os

from hypothesis import given, settings
from hypothesis import strategies as st

SEEN: list[int] = []


def test_ci_profile_is_derandomized_without_database():
    if os.environ.get("HYPOTHESIS_PROFILE", "ci") != "ci":
        return  # a developer chose another profile on purpose
    current = settings()
    assert current.derandomize is True
    assert current.database is None
    assert current.deadline is None


@settings(max_examples=5)
@given(st.integers(0, 10**9))
def _draw(x: int) -> None:
    SEEN.append(x)


def test_the_same_examples_every_run():
    if os.environ.get("HYPOTHESIS_PROFILE", "ci") != "ci":
        return
    SEEN.clear()
    _draw()
    first = list(SEEN)
    SEEN.clear()
    _draw()
    assert SEEN == first and len(first) == 5

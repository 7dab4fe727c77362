"""engine.datasets: the generated site sets refuse what is not a count or a seed with a
ValueError naming it (the CLI's ``--data halton:N:SEED`` shows that message as it is)."""

from __future__ import annotations

import numpy as np
import pytest

import engine
from engine import datasets

GENERATORS = [datasets.halton, datasets.uniform, datasets.clustered]


@pytest.mark.parametrize("generator", GENERATORS, ids=lambda g: g.__name__)
@pytest.mark.parametrize("count", ["12", "1.5", None, True, 2.5, 0, -3, float("nan"), float("inf")])
def test_a_count_that_is_not_a_positive_integer_is_refused_naming_the_count(generator, count):
    """Regression: None was a TypeError, inf an OverflowError, '1.5' said "invalid literal for
    int() with base 10", and True made one site."""
    with pytest.raises(ValueError, match="number of points must be a positive integer"):
        generator(count)


@pytest.mark.parametrize("generator", GENERATORS, ids=lambda g: g.__name__)
@pytest.mark.parametrize("seed", [-1, 1.5, "3", None, True])
def test_a_seed_that_is_not_a_non_negative_integer_is_refused_naming_the_seed(generator, seed):
    """Regression: -1 said numpy's "expected non-negative integer" (no word of a seed), 1.5 was
    a TypeError, and None drew fresh entropy (a set that no seed reproduces)."""
    with pytest.raises(ValueError, match="seed must be a non-negative integer"):
        generator(20, seed=seed)


def test_a_negative_seed_in_a_data_spec_is_named():
    with pytest.raises(ValueError, match="seed must be a non-negative integer, got -1"):
        datasets.sites("halton:10:-1")


@pytest.mark.parametrize("generator", GENERATORS, ids=lambda g: g.__name__)
def test_integral_counts_and_seeds_of_any_integer_type_give_the_same_set(generator):
    expected = generator(20, seed=3)
    for count, seed in [(np.int64(20), np.uint8(3)), (20.0, 3.0), (20, np.int32(3))]:
        got = generator(count, seed=seed)
        np.testing.assert_array_equal(got[0], expected[0])
        np.testing.assert_array_equal(got[1], expected[1])
    assert engine.datasets.sites("uniform:20:3")[0].tolist() == datasets.uniform(20, seed=3)[0].tolist()

"""Seeded terrain families."""

from __future__ import annotations

import numpy as np
import pytest

from tcover.formats.instance import FAMILIES
from tcover.model.generate import generate_heights


@pytest.mark.parametrize("family", FAMILIES)
def test_each_family_is_reproducible_and_scaled(family):
    a = generate_heights(family, 40, 50, relief=100.0, seed=3)
    b = generate_heights(family, 40, 50, relief=100.0, seed=3)
    c = generate_heights(family, 40, 50, relief=100.0, seed=4)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert a.shape == (40, 50) and np.isfinite(a).all()
    assert a.min() == 0.0
    assert 5.0 < a.max() < 300.0


def test_families_have_their_character():
    """Flat terrain is gentle; hills rise well above their surroundings; valleys cut down."""
    flat = generate_heights("flat", 64, 64, relief=100.0, seed=1)
    hills = generate_heights("hills", 64, 64, relief=100.0, seed=1)
    valleys = generate_heights("valleys", 64, 64, relief=100.0, seed=1)
    assert flat.max() < 0.5 * hills.max()
    assert np.median(hills) < 0.5 * hills.max()  # mostly low ground with peaks
    assert np.median(valleys) > 0.5 * valleys.max()  # mostly high ground cut by valleys


def test_relief_scales_heights():
    a = generate_heights("ridges", 30, 30, relief=50.0, seed=2)
    b = generate_heights("ridges", 30, 30, relief=100.0, seed=2)
    np.testing.assert_allclose(b, 2 * a)

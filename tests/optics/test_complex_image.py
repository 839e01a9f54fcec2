"""The complex image of eq. 1."""

import numpy as np
import pytest

from psvs_sim.errors import InvalidInputError
from psvs_sim.optics import blend


def test_eq1_values_rounding_and_dtype():
    left = np.array([[0, 255, 100], [200, 7, 255]], np.uint8)
    right = np.array([[0, 255, 51], [100, 8, 0]], np.uint8)
    out = blend(left, right)
    assert out.dtype == np.uint8
    assert out.tolist() == [[0, 255, 76], [150, 8, 128]]  # 75.5 -> 76, 7.5 -> 8, 127.5 -> 128
    assert blend(left, right, k=0.8)[0, 2] == round(0.8 * 100 + 0.2 * 51)  # 90.2 -> 90


def test_saturates_at_255_and_accepts_float_rgb():
    left = np.full((4, 5, 3), 255.0)
    right = np.full((4, 5, 3), 254.9)
    out = blend(left, right, 0.3)
    assert out.shape == (4, 5, 3) and np.all(out == 255)


def test_bad_inputs_name_the_problem():
    a = np.zeros((3, 3), np.uint8)
    with pytest.raises(InvalidInputError, match="same shape"):
        blend(a, np.zeros((3, 4), np.uint8))
    with pytest.raises(InvalidInputError, match="same shape"):
        blend(np.zeros((3, 4), np.uint8), a)
    with pytest.raises(InvalidInputError, match="k must"):
        blend(a, a, 1.0)
    with pytest.raises(InvalidInputError, match=r"\[0, 255\]"):
        blend(a, np.full((3, 3), 300.0))
    with pytest.raises(InvalidInputError, match=r"right must be finite"):
        blend(a, np.full((3, 3), np.nan))
    with pytest.raises(InvalidInputError, match="dtype"):
        blend(a, np.zeros((3, 3), bool))


def test_every_pixel_is_eq1_rounded_half_up_for_uint8_and_real_images():
    """Random images against eq. 1 by NumPy in float64, floor(x + 0.5): with k a binary
    fraction (5/8, 1/4) every k IL + (1 - k) IR is exact in float32 and float64, so the uint8
    and the real-valued inputs give the same pixels, ties (x.5) rounded up."""
    rng = np.random.default_rng(3)
    L = rng.integers(0, 256, (40, 30, 3), dtype=np.uint8)
    R = rng.integers(0, 256, (40, 30, 3), dtype=np.uint8)
    for k in (0.625, 0.25):
        expect = np.floor(k * L.astype(np.float64) + (1 - k) * R.astype(np.float64) + 0.5)
        assert np.any(expect - (k * L + (1 - k) * R.astype(np.float64)) == 0.5)  # there are ties
        for a, b in ((L, R), (L.astype(np.float64), R.astype(np.float64)), (L.astype(np.int16), R)):
            out = blend(a, b, k)
            assert out.dtype == np.uint8 and np.array_equal(out, expect.astype(np.uint8))


def test_a_uint8_image_blends_as_the_same_image_in_floats():
    """With k = 0.3, 0.1 or 0.7 (not binary fractions) k IL + (1 - k) IR falls within an ulp
    of x.5 for many integer pairs (3 L + 7 R = 5 mod 10): eq. 1 in float64 by NumPy decides
    them, for uint8 and real-valued inputs alike (a uint8 path in float32 rounded 2 % of
    these pixels the other way: a bug, fixed)."""
    rng = np.random.default_rng(5)
    L = rng.integers(0, 256, (60, 50), dtype=np.uint8)
    R = rng.integers(0, 256, (60, 50), dtype=np.uint8)
    for k in (0.3, 0.1, 0.7):
        expect = np.floor(k * L.astype(np.float64) + (1 - k) * R.astype(np.float64) + 0.5).astype(np.uint8)
        assert np.array_equal(blend(L, R, k), expect) and np.array_equal(blend(L.astype(float), R.astype(float), k), expect)


def test_images_at_the_ends_of_the_range_and_empty_images():
    """Real-valued images may reach 0 and 255 (not beyond); empty images blend to empty ones."""
    a, b = np.full((2, 2), 0.0), np.full((2, 2), 255.0)
    assert blend(a, b, 0.5).tolist() == [[128, 128], [128, 128]]  # 127.5 rounds up
    assert blend(b, b, 0.5).tolist() == [[255, 255], [255, 255]] and blend(a, a).tolist() == [[0, 0], [0, 0]]
    for bad in (-1e-9, 255.0 + 1e-9):
        with pytest.raises(InvalidInputError, match=r"left must lie within \[0, 255\]"):
            blend(np.full((2, 2), bad), b)
    empty = blend(np.zeros((0, 3)), np.zeros((0, 3), np.uint8))
    assert empty.shape == (0, 3) and empty.dtype == np.uint8


@pytest.mark.parametrize("k", [0.0, 1.0, -0.2, 1.5, True, np.nan, np.inf, np.array([0.5]), None])
def test_k_must_be_a_number_strictly_between_0_and_1(k):
    a = np.zeros((2, 2), np.uint8)
    with pytest.raises(InvalidInputError, match="k must be a number"):
        blend(a, a, k)


def test_k_may_be_any_real_scalar_inside_the_interval():
    a, b = np.full((1, 1), 200, np.uint8), np.full((1, 1), 100, np.uint8)
    assert blend(a, b, np.float32(0.25))[0, 0] == 125 and blend(a, b, 1e-9)[0, 0] == 100 and blend(a, b, 1 - 1e-9)[0, 0] == 200


@pytest.mark.parametrize("bad, why", [(np.zeros((2, 2), complex), "dtype"), (np.array([["a", "b"], ["c", "d"]]), "dtype"),
                                      (np.zeros((2, 2), bool), "dtype"), (np.full((2, 2), np.inf), "finite"),
                                      (np.full((2, 2), -np.inf), "finite")])
def test_images_that_are_not_real_and_finite_are_refused_on_either_side(bad, why):
    a = np.zeros((2, 2), np.uint8)
    for left, right, name in ((bad, a, "left"), (a, bad, "right")):
        with pytest.raises(InvalidInputError, match=f"{name} must.*{why}"):
            blend(left, right)

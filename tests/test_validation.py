"""The package's one set of scalar argument checks (modalctl._core.validation).

An internal on purpose: the designers, the analysis functions and the ground
motions all word their messages through `check_scalar`, in one of the two
wordings pinned in docs/errors.md; these tests hold the two together.
"""

import math
import re

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

# internal: the shared argument checks are tested below the public functions using them
from modalctl._core.validation import check_positive_scalar, check_real, check_scalar

FINITE = st.floats(allow_nan=False, allow_infinity=False)


@given(FINITE)
def test_bounds_in_both_wordings(x):
    for bound, ok in (("> 0", x > 0), ("positive", x > 0), (">= 0", x >= 0),
                      ("non-negative", x >= 0)):
        if ok:
            assert check_scalar(x, "S0", " s", bound=bound) == x
            continue
        got = f"{x:g} s" if bound[0].isalpha() else f"{x} s"
        with pytest.raises(ValueError, match=f"^S0 must be {re.escape(bound)}, got "
                                             f"{re.escape(got)}$"):
            check_scalar(x, "S0", " s", bound=bound)


def test_the_pinned_messages():
    with pytest.raises(ValueError, match=r"^S0 must be > 0, got -1\.0$"):
        check_positive_scalar(-1, "S0")
    with pytest.raises(ValueError, match=r"^dt must be positive, got -0\.01 s$"):
        check_scalar(-0.01, "dt", " s", bound="positive", strict=True)
    with pytest.raises(ValueError, match=r"^taper must be non-negative, got -1 s$"):
        check_scalar(-1, "taper", " s", bound="non-negative", strict=True)
    assert check_positive_scalar(0, "x", allow_zero=True) == 0.0


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("strict", [False, True])
def test_non_finite_is_a_value_error_in_both(value, strict):
    with pytest.raises(ValueError, match=f"^x must be finite, got {value}$"):
        check_scalar(value, "x", strict=strict)


def test_strict_takes_numbers_only_and_names_the_type():
    for bad, shown in ((True, "bool True"), ("0.01", "str '0.01'"),
                       (np.array(1.0), "ndarray array(1.)"), (None, "NoneType None")):
        with pytest.raises(TypeError, match=f"^dt must be a real number, got "
                                            f"{re.escape(shown)}$"):
            check_scalar(bad, "dt", strict=True)
    assert check_scalar(np.float32(0.5), "dt", strict=True) == 0.5
    # the lenient form takes what float() takes, and names the value
    assert check_scalar(np.array(2.0), "R1") == 2.0
    with pytest.raises(TypeError, match=r"^R1 must be a real number, got \[0\.1, 0\.2\]$"):
        check_scalar([0.1, 0.2], "R1")


def test_check_real_refuses_booleans_strings_and_complex_entries():
    check_real([1.0, np.array([2, 3])], "Q")
    for bad, what in (([1.0, True], "a boolean"), (np.array(["1"]), "strings"),
                      ((1.0, 2j), "a complex value"), (np.array([1j]), "complex values")):
        with pytest.raises(TypeError, match=f"^Q must be real numbers, got {what} in "):
            check_real(bad, "Q")

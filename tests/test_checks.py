"""sparedof.checks and sparedof.kernels: the shared input checks and the kernel switch."""

from __future__ import annotations

import numpy as np
import pytest

from sparedof.checks import as_array, as_vector, positive, readonly
from sparedof.errors import ConfigurationError, NonFiniteError, ShapeError
from sparedof.kernels import ENV_VAR, use_reference


def test_as_vector_passes_a_good_vector_through_uncopied() -> None:
    q = np.array([0.1, 0.2, 0.3])
    assert as_vector("q", q, 3) is q
    np.testing.assert_array_equal(as_vector("q", [1, 2, 3], 3), [1.0, 2.0, 3.0])


@pytest.mark.parametrize(
    ("value", "error"),
    [
        ([1.0, 2.0], ShapeError),
        ([1j, 2, 3], ShapeError),
        ("abc", ShapeError),
        ([[1.0], [1.0, 2.0]], ShapeError),
        ([np.nan, 1.0, 1.0], NonFiniteError),
        (np.array([np.inf, 0.0, 0.0]), NonFiniteError),
    ],
)
def test_as_vector_refuses_bad_input_with_a_typed_error(value: object, error: type) -> None:
    with pytest.raises(error, match="q"):
        as_vector("q", value, 3)


def test_as_array_checks_each_fixed_axis() -> None:
    assert as_array("J", np.ones((2, 5)), (2, None)).shape == (2, 5)
    with pytest.raises(ShapeError, match=r"\(3, any\)"):
        as_array("J", np.ones((2, 5)), (3, None))
    assert np.isnan(as_array("x", [np.nan], (1,), finite=False)[0])


def test_positive() -> None:
    assert positive("dt", "0.5") == 0.5
    assert positive("n", 3.0, integer=True) == 3
    for bad in (0, -1, float("nan"), float("inf"), True, 1j, "x", None):
        with pytest.raises(ConfigurationError, match="dt"):
            positive("dt", bad)
    with pytest.raises(ConfigurationError):
        positive("n", 2.5, integer=True)


def test_readonly_marks_in_place() -> None:
    a = np.zeros(3)
    assert readonly(a) is a
    with pytest.raises(ValueError):
        a[0] = 1.0


def test_kernel_switch(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(ENV_VAR, "reference")
    assert use_reference()
    monkeypatch.setenv(ENV_VAR, "fast")
    assert not use_reference()
    monkeypatch.setenv(ENV_VAR, "turbo")
    with pytest.raises(ConfigurationError, match="reference"):
        use_reference()

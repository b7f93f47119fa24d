"""AlternatingDither: a zero-mean excitation added to a wrapped task's error."""

from __future__ import annotations

import numpy as np
import pytest

from sparedof.errors import ConfigurationError
from sparedof.tasks import AlternatingDither, Posture, State


def test_error_alternates_around_the_wrapped_error() -> None:
    posture = Posture(4, {2: -np.pi / 3}, gain=2.0)
    dither = AlternatingDither(posture, amplitude=0.05, dt=0.033)
    q = np.array([0.0, 0.1, 0.2, 0.3])
    base = posture.error(State(0.0, q))
    errors = [dither.error(State(k * 0.033, q)) - base for k in range(10)]
    # ±amplitude/K, flipping sign every step: zero mean over any pair of steps
    np.testing.assert_allclose(np.abs(errors), 0.05 / 2.0)
    assert [float(np.sign(e[0])) for e in errors[:4]] == [-1.0, 1.0, -1.0, 1.0]
    np.testing.assert_allclose(np.sum(errors, axis=0), 0.0, atol=1e-15)


def test_everything_else_is_the_wrapped_task() -> None:
    posture = Posture(4, {2: -np.pi / 3}, gain=1.0, name="posture")
    dither = AlternatingDither(posture, amplitude=0.05, dt=0.01)
    state = State(0.0, np.zeros(4))
    assert (dither.name, dither.gain, dither.selection) == ("posture", 1.0, posture.selection)
    np.testing.assert_array_equal(dither.jacobian(state), posture.jacobian(state))
    assert dither.null_space(state) is None


def test_zero_amplitude_is_the_task_unchanged() -> None:
    posture = Posture(4, {2: 0.5})
    dither = AlternatingDither(posture, amplitude=0.0, dt=0.01)
    state = State(0.01, np.zeros(4))
    np.testing.assert_array_equal(dither.error(state), posture.error(state))


@pytest.mark.parametrize(("amplitude", "dt"), [(-0.1, 0.01), (float("nan"), 0.01), (0.1, 0.0)])
def test_bad_settings_raise(amplitude: float, dt: float) -> None:
    with pytest.raises(ConfigurationError, match="dither"):
        AlternatingDither(Posture(4, {2: 0.5}), amplitude=amplitude, dt=dt)

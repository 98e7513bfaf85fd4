import math

import numpy as np
import pytest

from flightcombat.jsbsim_env.actions import action_to_controls, throttle_action, validate_action


def test_mapping_table():
    assert action_to_controls(validate_action(np.array([-1, -1, 0, 0, 0.0]))) == (0, 0, 0, 0, 0)
    assert action_to_controls(validate_action(np.array([0, 1, -1, 1, 0.5]))) == (
        0.5,
        1.0,
        -1,
        1,
        0.5,
    )
    assert action_to_controls(validate_action([1, 0.01, 0, 0, 0]))[:2] == (1.0, 1.0)
    # The f16 model deploys the speedbrake only at exactly 1: no partial commands.
    assert action_to_controls(validate_action([1, 0.0, 0, 0, 0]))[1] == 0.0


def test_out_of_range_is_clipped():
    assert validate_action(np.array([3, -7, 1.5, -1.5, 0.2], dtype=np.float32)) == pytest.approx(
        (1, -1, 1, -1, 0.2)
    )


@pytest.mark.parametrize("index", range(5))
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_raises_naming_the_index(index, bad):
    a = np.zeros(5, dtype=np.float32)
    a[index] = bad
    with pytest.raises(ValueError, match=rf"action\[{index}\]"):
        validate_action(a)


@pytest.mark.parametrize("shape", [(4,), (6,), (1, 5), ()])
def test_wrong_shape_raises(shape):
    with pytest.raises(ValueError, match="shape"):
        validate_action(np.zeros(shape))


def test_non_numeric_raises():
    with pytest.raises(ValueError, match="numbers"):
        validate_action(["a", "b", "c", "d", "e"])


def test_throttle_inverse():
    for cmd in (0.0, 0.3, 0.5, 1.0):
        assert action_to_controls((throttle_action(cmd), 0, 0, 0, 0))[0] == pytest.approx(cmd)

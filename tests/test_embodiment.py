import math

import numpy as np
import pytest

from ea_nav_core.correction import BINS_DEG, decode_correction, rotate_trajectory
from ea_nav_core.embodiment import ROBOT_PROFILES, Embodiment, robot_profile


def test_vector_order_and_dtype():
    m = Embodiment(0.7, 0.31, 0.4, 0.15).as_vector()
    assert m.dtype == np.float32
    np.testing.assert_allclose(m, [0.7, 0.31, 0.4, 0.15], rtol=1e-6)
    assert Embodiment.from_vector(m) == Embodiment(*m.tolist())


@pytest.mark.parametrize(
    ('kwargs', 'field'),
    [
        ({'length': -0.1}, 'length'),
        ({'width': 0.0}, 'width'),
        ({'height': math.nan}, 'height'),
        ({'length': math.inf}, 'length'),
        ({'max_traversable_height': -0.01}, 'max_traversable_height'),
        ({'max_traversable_height': 0.5}, 'max_traversable_height'),  # >= height 0.4
        ({'width': 'wide'}, 'width'),
        ({'height': True}, 'height'),
    ],
)
def test_invalid_values_name_the_field(kwargs, field):
    values = {'length': 0.7, 'width': 0.31, 'height': 0.4, 'max_traversable_height': 0.15}
    values.update(kwargs)
    with pytest.raises(ValueError, match=field):
        Embodiment(**values)


def test_presets_exist_and_are_valid():
    for name in ('turtlebot3_burger', 'turtlebot4', 'go2'):
        body = Embodiment.preset(name)
        assert body.max_traversable_height < body.height
        assert robot_profile(name).max_linear_speed > 0
    assert (
        Embodiment.preset('go2').max_traversable_height
        > Embodiment.preset('turtlebot4').max_traversable_height
    )  # legs step over curbs
    with pytest.raises(ValueError, match='unknown robot'):
        Embodiment.preset('roomba')
    assert set(ROBOT_PROFILES) >= {'turtlebot3_burger', 'turtlebot4', 'go2'}


def test_scaled_keeps_height():
    body = Embodiment(0.4, 0.3, 0.3, 0.02).scaled(2.0)
    assert (body.length, body.width, body.height) == (0.8, 0.6, 0.3)


def test_bins():
    assert BINS_DEG.shape == (19,)
    assert BINS_DEG[0] == -45 and BINS_DEG[-1] == 45 and BINS_DEG[9] == 0
    np.testing.assert_allclose(np.diff(BINS_DEG), 5.0)


def test_decode_picks_smallest_feasible_angle():
    p = np.zeros(19)
    p[[2, 15, 16]] = 0.9  # -35, +30, +35
    assert decode_correction(p, 0.5) == 30.0
    p[9] = 0.6  # 0 deg feasible wins
    assert decode_correction(p, 0.5) == 0.0
    assert decode_correction(p, 0.95) is None
    tie = np.zeros(19)
    tie[[8, 10]] = 1.0  # -5 and +5: the negative one, documented
    assert decode_correction(tie, 0.5) == -5.0
    assert decode_correction(np.full(19, 0.5), 0.5) is None  # strictly greater than tau
    with pytest.raises(ValueError, match='19'):
        decode_correction(np.ones(18), 0.5)


def test_rotate_about_first_point_ccw():
    w = np.array([[1.0, 0.0], [2.0, 0.0], [3.0, 0.0]])
    r = rotate_trajectory(w, 90.0)
    np.testing.assert_allclose(r, [[1.0, 0.0], [1.0, 1.0], [1.0, 2.0]], atol=1e-12)
    robot = rotate_trajectory(w, 90.0, origin=(0.0, 0.0))
    np.testing.assert_allclose(robot, [[0.0, 1.0], [0.0, 2.0], [0.0, 3.0]], atol=1e-12)
    back = rotate_trajectory(rotate_trajectory(w, -30.0), 30.0)
    np.testing.assert_allclose(back, w, atol=1e-12)

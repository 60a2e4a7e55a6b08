"""The paper's metrics on small hand-made arrays with known answers."""

import math

import numpy as np
import pytest

from ea_nav_core.correction import BINS_DEG
from ea_nav_core.metrics import (
    Episode,
    correction_metrics,
    navigation_metrics,
    paired_rate_difference_interval,
    perception_metrics,
    random_correction_baseline,
    rate_difference_interval,
    wilson_interval,
)


def test_perception_metrics_hand_worked():
    true = np.array([-0.2, 0.1, 0.4, 0.8, 1.5, -0.1])
    pred = np.array([0.3, 0.7, 0.2, 0.45, 2.0, 0.6])
    m = perception_metrics(pred, true, delta=0.5)
    # Truly high-risk (< 0.5): indices 0, 1, 2, 5; predicted high-risk among them: 0, 2 -> 2/4.
    assert m['TPR'] == pytest.approx(0.5)
    # True collisions (< 0): 0, 5; predicted high-risk: 0 -> 1/2.
    assert m['TPR_star'] == pytest.approx(0.5)
    # Truly safe: 3, 4; predicted high-risk: 3 (0.45) -> 1/2.
    assert m['FAR'] == pytest.approx(0.5)
    assert m['MAE'] == pytest.approx(np.mean([0.5, 0.6, 0.2, 0.35, 0.5, 0.7]))
    assert set(m) == {'TPR', 'TPR_star', 'FAR', 'MAE'}


def test_perception_per_waypoint_input_takes_the_minimum():
    true = np.array([[1.0, 0.3, 2.0], [1.0, 1.0, 1.0]])
    pred = np.array([[1.0, 0.6, 2.0], [1.0, 0.4, 1.0]])
    m = perception_metrics(pred, true)
    assert m['TPR'] == 0.0  # sample 0 is high-risk (0.3) but predicted 0.6
    assert m['FAR'] == 1.0  # sample 1 is safe but predicted 0.4
    assert math.isnan(m['TPR_star'])  # no collision
    assert m['MAE'] == pytest.approx(0.9 / 6)


def test_perception_edge_cases():
    empty = perception_metrics([], [])
    assert all(math.isnan(v) for v in empty.values())
    safe = perception_metrics([1.0, 2.0], [1.0, np.inf])
    assert math.isnan(safe['TPR']) and safe['FAR'] == 0.0 and safe['MAE'] == 0.0
    with pytest.raises(ValueError, match='pred_min'):
        perception_metrics([np.nan], [1.0])
    with pytest.raises(ValueError, match='match'):
        perception_metrics([1.0, 2.0], [1.0])


def _onehot(*angles):
    row = np.zeros(BINS_DEG.size, dtype=bool)
    for a in angles:
        row[BINS_DEG == a] = True
    return row


def test_correction_metrics_hand_worked():
    p = np.full((3, 19), 0.1)
    p[0, BINS_DEG == 10] = 0.9  # decodes to 10, feasible
    p[0, BINS_DEG == -20] = 0.8
    p[1, BINS_DEG == -5] = 0.7  # decodes to -5, not feasible
    p[1, BINS_DEG == 5] = 0.7  # tie +-5: the negative bin first
    # sample 2: nothing above tau: a failure, no decoded angle
    feasible = np.stack([_onehot(10, 15), _onehot(5), _onehot(-45)])
    m = correction_metrics(p, feasible, tau=0.5)
    assert m['CSR'] == pytest.approx(1 / 3)
    assert m['MDA'] == pytest.approx((10 + 5) / 2)
    # predicted: {10, -20}, {-5, 5}, {}; labels: {10, 15}, {5}, {-45}
    # intersection 2 (10, 5); union 4 + 4 - 2 = 6.
    assert m['IoU_bin'] == pytest.approx(2 / 6)
    only_first = correction_metrics(p, feasible, 0.5, high_risk=[True, False, False])
    assert only_first == {'CSR': 1.0, 'MDA': 10.0, 'IoU_bin': pytest.approx(1 / 3)}


def test_correction_metrics_edge_cases():
    empty = correction_metrics(np.zeros((0, 19)), np.zeros((0, 19), bool), 0.5)
    assert all(math.isnan(v) for v in empty.values())
    none = correction_metrics(np.zeros((2, 19)), np.zeros((2, 19), bool), 0.5)
    assert none['CSR'] == 0.0 and math.isnan(none['MDA']) and math.isnan(none['IoU_bin'])
    with pytest.raises(ValueError, match='19'):
        correction_metrics(np.zeros((2, 18)), np.zeros((2, 18), bool), 0.5)


def test_random_baseline_all_feasible_none_feasible_and_expected_angle():
    n = 4000
    all_ok = random_correction_baseline(np.ones((n, 19), bool), seed=0)
    assert all_ok['CSR'] == 1.0 and math.isnan(all_ok['IoU_bin'])
    assert all_ok['MDA'] == pytest.approx(22.5, abs=0.6)  # E|U(-45, 45)| = 22.5
    assert random_correction_baseline(np.zeros((n, 19), bool), seed=0)['CSR'] == 0.0
    # Only the 0 bin feasible: the nearest bin is 0 for angles in (-2.5, 2.5): 5/90.
    zero_only = np.tile(_onehot(0), (n, 1))
    assert random_correction_baseline(zero_only, seed=1)['CSR'] == pytest.approx(5 / 90, abs=0.012)
    # The two ends +-45 take only half a bin each: (2.5 + 2.5) / 90.
    ends = np.tile(_onehot(-45, 45), (n, 1))
    assert random_correction_baseline(ends, seed=2)['CSR'] == pytest.approx(5 / 90, abs=0.012)
    a = random_correction_baseline(zero_only, rng=np.random.default_rng(5))
    b = random_correction_baseline(zero_only, rng=np.random.default_rng(5))
    assert a == b
    assert math.isnan(random_correction_baseline(np.zeros((0, 19), bool))['CSR'])


def test_navigation_metrics_hand_worked_and_empty():
    episodes = [
        Episode(success=True, collided=False, path_length_m=10.0, shortest_path_m=8.0),
        {'success': True, 'collided': True, 'path_length_m': 4.0, 'shortest_path_m': 5.0},
        Episode(success=False, collided=True, path_length_m=3.0, shortest_path_m=6.0),
        Episode(success=False, collided=False, path_length_m=0.0, shortest_path_m=2.0),
    ]
    m = navigation_metrics(episodes)
    assert m['SR'] == 0.5 and m['CR'] == 0.5
    # SPL: 8/10, 5/max(4, 5) = 1, 0, 0 -> 1.8 / 4.
    assert m['SPL'] == pytest.approx(0.45)
    assert all(math.isnan(v) for v in navigation_metrics([]).values())
    with pytest.raises(ValueError, match='shortest_path_m'):
        navigation_metrics([Episode(True, False, 1.0, 0.0)])
    with pytest.raises(ValueError, match='success'):
        navigation_metrics([{'collided': False}])


def test_wilson_interval_hand_worked():
    # z = 1.96, z^2 = 3.8416, n = 10: denominator 1 + z^2 / n = 1.38416.
    # 0/10: centre (0 + 3.8416 / 20) / 1.38416 = 0.138770, half-width
    #   1.96 * sqrt(0 + 3.8416 / 400) / 1.38416 = 0.138770 -> [0, 0.277540].
    lo, hi = wilson_interval(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.277540, abs=1e-6)
    # 10/10: the mirror image -> [0.722460, 1].
    lo, hi = wilson_interval(10, 10)
    assert lo == pytest.approx(0.722460, abs=1e-6) and hi == 1.0
    # 5/10: centre 0.5, half-width 1.96 * sqrt(0.025 + 0.009604) / 1.38416 = 0.263410.
    lo, hi = wilson_interval(5, 10)
    assert lo == pytest.approx(0.236590, abs=1e-6) and hi == pytest.approx(0.763410, abs=1e-6)
    # z = 1: 5/10 -> centre 0.5, half-width sqrt(0.025 + 0.0025) / 1.1 = 0.150756.
    lo, hi = wilson_interval(5, 10, z=1.0)
    assert (lo, hi) == (pytest.approx(0.349244, abs=1e-6), pytest.approx(0.650756, abs=1e-6))
    assert all(math.isnan(v) for v in wilson_interval(0, 0))
    with pytest.raises(ValueError, match='successes'):
        wilson_interval(11, 10)
    with pytest.raises(ValueError, match='z'):
        wilson_interval(1, 10, z=0.0)


def test_paired_rate_difference_interval_hand_worked():
    # Altman et al. (2000), Table 6.2's counts: 14 both, 5 first only, 0 second only, 22 neither
    # (n 41). Rates 19/41 = 0.463415 and 14/41 = 0.341463; Wilson [0.320560, 0.612538] and
    # [0.215586, 0.494504]; A = 14 * 22 - 0 = 308 > n / 2, so 308 - 20.5 = 287.5 over
    # sqrt(19 * 22 * 14 * 27) = sqrt(158004): phi = 0.723276. d = 5 / 41 = 0.121951;
    # lo = d - sqrt(0.142855^2 - 2 phi 0.142855 * 0.153041 + 0.153041^2) = 0.011481,
    # hi = d + sqrt(0.149123^2 - 2 phi 0.149123 * 0.125877 + 0.125877^2) = 0.226494.
    d, lo, hi = paired_rate_difference_interval(14, 5, 0, 22)
    assert d == pytest.approx(5 / 41)
    assert lo == pytest.approx(0.011481, abs=1e-6) and hi == pytest.approx(0.226494, abs=1e-6)
    # the same rates as independent samples: wider on both sides
    _, lo_u, hi_u = rate_difference_interval(19, 41, 14, 41)
    assert lo_u < lo - 0.05 and hi_u > hi + 0.05
    # no discordant world does not collapse the interval to a point
    d, lo, hi = paired_rate_difference_interval(5, 0, 0, 5)
    assert d == 0.0 and lo == pytest.approx(-hi) and 0.1 < hi < 0.3
    # A = 0 (phi 0): the unpaired interval; A < 0 (discordance above chance): wider than it
    assert paired_rate_difference_interval(2, 2, 2, 2) == pytest.approx(
        rate_difference_interval(4, 8, 4, 8)
    )
    assert paired_rate_difference_interval(1, 3, 3, 1)[2] > rate_difference_interval(4, 8, 4, 8)[2]
    # many worlds: the paired Wald interval d +- 1.96 sqrt((b + c) / n^2 - (b - c)^2 / n^3)
    d, lo, hi = paired_rate_difference_interval(6000, 800, 600, 2600)
    half = 1.96 * math.sqrt(1400 / 1e8 - 200**2 / 1e12)
    assert lo == pytest.approx(0.02 - half, abs=2e-5) and hi == pytest.approx(
        0.02 + half, abs=2e-5
    )
    assert all(math.isnan(v) for v in paired_rate_difference_interval(0, 0, 0, 0))
    with pytest.raises(ValueError, match='paired counts'):
        paired_rate_difference_interval(1, -1, 0, 0)


def test_rate_difference_interval_hand_worked():
    # 5/10 - 0/10 = 0.5; Wilson: [0.236590, 0.763410] and [0, 0.277540].
    # lo = 0.5 - sqrt(0.263410^2 + 0.277540^2) = 0.5 - 0.382640 = 0.117360,
    # hi = 0.5 + sqrt(0.263410^2 + 0^2) = 0.763410.
    d, lo, hi = rate_difference_interval(5, 10, 0, 10)
    assert d == 0.5
    assert lo == pytest.approx(0.117360, abs=1e-6) and hi == pytest.approx(0.763410, abs=1e-6)
    d, lo, hi = rate_difference_interval(0, 10, 5, 10)  # the other way round: mirrored
    assert d == -0.5
    assert lo == pytest.approx(-0.763410, abs=1e-6) and hi == pytest.approx(-0.117360, abs=1e-6)
    d, lo, hi = rate_difference_interval(5, 10, 5, 10)
    assert (
        d == 0.0 and lo == pytest.approx(-hi) and hi == pytest.approx(0.263410 * 2**0.5, abs=1e-6)
    )
    assert all(math.isnan(v) for v in rate_difference_interval(1, 0, 1, 2))

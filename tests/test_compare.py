"""ea-nav compare: two evaluations paired by world, with intervals and won / lost worlds."""

import csv

import pytest

from ea_nav_core.cli import main
from ea_nav_core.evaluate.compare import compare

NAV_COLUMNS = ['method', 'world', 'seed', 'body', 'success', 'collided', 'timeout', 'robot']


def _write(path, rows, columns=NAV_COLUMNS):
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, 'w', newline='') as f:
        w = csv.DictWriter(f, fieldnames=columns)
        w.writeheader()
        w.writerows(rows)


def _nav(method, seed, success, collided=False, world='hard'):
    return {
        'method': method,
        'world': world,
        'seed': seed,
        'body': 'turtlebot4',
        'success': success,
        'collided': collided,
        'timeout': not success and not collided,
        'robot': 'turtlebot4',
    }


def test_paired_difference_counts_discordant_worlds(tmp_path):
    # A arrives in worlds 0-7, B in 0-3 and 8-9; B collides in world 4
    a = [_nav('ours_corr', s, s < 8) for s in range(10)]
    b = [_nav('ours_corr', s, s < 4 or s >= 8, collided=s == 4) for s in range(10)]
    _write(tmp_path / 'a' / 'table4_navigation_episodes.csv', a)
    _write(tmp_path / 'b' / 'table4_navigation_episodes.csv', b)
    text, summary = compare(tmp_path / 'a', tmp_path / 'b')
    sr = summary['table4_navigation']['success']
    assert sr['n'] == 10
    assert sr['a'] == pytest.approx(0.8) and sr['b'] == pytest.approx(0.6)
    assert sr['d'] == pytest.approx(0.2) and sr['lo'] < 0.2 < sr['hi']
    assert (sr['a_only'], sr['b_only']) == (4, 2)
    # the report's interval is the paired one (4 both, 4 A only, 2 B only, 0 neither): it uses
    # that the worlds are shared, and differs from the unpaired one the summary keeps too
    from ea_nav_core.metrics import paired_rate_difference_interval

    _, lo_p, hi_p = paired_rate_difference_interval(4, 4, 2, 0)
    assert (sr['lo_paired'], sr['hi_paired']) == pytest.approx((lo_p, hi_p))
    assert (lo_p, hi_p) != pytest.approx((sr['lo'], sr['hi']))
    assert f'+20.0 [{100 * lo_p:+.1f}, {100 * hi_p:+.1f}]' in text
    cr = summary['table4_navigation']['collided']
    assert (cr['a'], cr['b']) == (0.0, 0.1)
    # a collision of B counts as a world where A did better
    assert '| **all** | 10 |' in text and '| 1 / 0 |' in text


def test_only_shared_worlds_are_paired_and_methods_can_differ(tmp_path):
    a = [_nav('ours_corr', s, True) for s in range(6)]
    b = [_nav('reactive', s, s % 2 == 0) for s in range(2, 8)]
    _write(tmp_path / 'a' / 'table4_navigation_episodes.csv', a)
    _write(tmp_path / 'b' / 'table4_navigation_episodes.csv', b)
    text, summary = compare(tmp_path / 'a', tmp_path / 'b', 'ours_corr', 'reactive')
    sr = summary['table4_navigation']['success']
    assert sr['n'] == 4  # worlds 2-5
    assert sr['b'] == pytest.approx(0.5)
    assert '2 episodes of A and 2 of B had no partner' in text


def test_errors_name_the_method_and_the_missing_files(tmp_path):
    _write(tmp_path / 'a' / 'table4_navigation_episodes.csv', [_nav('ours_corr', 0, True)])
    _write(tmp_path / 'b' / 'table4_navigation_episodes.csv', [_nav('reactive', 0, True)])
    with pytest.raises(ValueError, match="no episodes of method 'ours_corr'.*reactive"):
        compare(tmp_path / 'a', tmp_path / 'b')
    (tmp_path / 'c').mkdir()
    with pytest.raises(FileNotFoundError, match='share no'):
        compare(tmp_path / 'a', tmp_path / 'c')
    _write(tmp_path / 'd' / 'table4_navigation_episodes.csv', [_nav('ours_corr', 1, True)])
    with pytest.raises(ValueError, match='no episode of A shares its world'):
        compare(tmp_path / 'a', tmp_path / 'd')


def test_embodiment_table_compares_route_match_per_size(tmp_path):
    columns = [*NAV_COLUMNS, 'size', 'route_match']

    def row(seed, size, match):
        r = _nav('ours_corr', seed, True, world='gap')
        r.update(body=f'go2:{size}', robot='go2', size=size, route_match=match)
        return r

    a = [row(s, size, size == 'Body') for s in range(4) for size in ('Body', 'Body++')]
    b = [row(s, size, True) for s in range(4) for size in ('Body', 'Body++')]
    _write(tmp_path / 'a' / 'table5_embodiment_episodes.csv', a, columns)
    _write(tmp_path / 'b' / 'table5_embodiment_episodes.csv', b, columns)
    text, summary = compare(tmp_path / 'a', tmp_path / 'b')
    rm = summary['table5_embodiment']['route_match']
    assert (rm['a'], rm['b'], rm['a_only'], rm['b_only']) == (0.5, 1.0, 0, 4)
    assert '| go2 gap Body | 4 | 100.0 | 100.0 |' in text
    assert '| go2 gap Body++ | 4 | 0.0 | 100.0 |' in text


def test_a_table_without_the_method_is_left_out_with_a_line(tmp_path):
    # Table 4 holds ours_corr and reactive, Table 5 ours_corr only (as ea-nav eval writes them)
    nav = [
        _nav(m, s, m == 'ours_corr' or s < 2) for m in ('ours_corr', 'reactive') for s in range(4)
    ]
    emb = [{**_nav('ours_corr', 0, True, world='gap'), 'size': 'Body', 'route_match': True}]
    _write(tmp_path / 'a' / 'table4_navigation_episodes.csv', nav)
    _write(
        tmp_path / 'a' / 'table5_embodiment_episodes.csv',
        emb,
        [*NAV_COLUMNS, 'size', 'route_match'],
    )
    text, summary = compare(tmp_path / 'a', tmp_path / 'a', 'ours_corr', 'reactive')
    assert set(summary) == {'table4_navigation'}
    assert summary['table4_navigation']['success']['a_only'] == 2
    assert (
        'Left out: ' in text
        and "table5_embodiment_episodes.csv: no episodes of method 'reactive'" in text
    )
    with pytest.raises(ValueError, match="no episodes of method 'expert'"):  # in no table
        compare(tmp_path / 'a', tmp_path / 'a', 'ours_corr', 'expert')


def test_cli_prints_and_writes_the_report(tmp_path, capsys):
    rows = [_nav('ours_corr', s, s < 3) for s in range(4)]
    _write(tmp_path / 'a' / 'table4_navigation_episodes.csv', rows)
    _write(tmp_path / 'b' / 'table4_navigation_episodes.csv', rows)
    out = tmp_path / 'cmp' / 'report.md'
    assert main(['compare', str(tmp_path / 'a'), str(tmp_path / 'b'), '--out', str(out)]) == 0
    assert '+0.0 [' in capsys.readouterr().out
    assert out.read_text().startswith('# ')
    assert main(['compare', str(tmp_path / 'a'), str(tmp_path / 'nowhere')]) == 2
    assert 'is not a directory' in capsys.readouterr().err

"""ea-nav-replay: every bag under bags/ replays deterministically and matches its golden output;
a truncated input says so, writes what it could and exits non-zero. Domain 43.

Golden files: ``tests/golden/<bag>.json``, made by ``python -m ea_nav_ros.replay --make-golden``
with the shipped checkpoint (its sha256 is in the file: a new checkpoint needs new goldens).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from ea_nav_ros.replay import GOLDEN_TOLERANCE, bag_directories, main
from msg_adapters.bags import open_bag

pytestmark = pytest.mark.ros
ROOT = Path(__file__).resolve().parents[1]
GOLDEN = ROOT / 'tests' / 'golden'
BAGS = bag_directories(ROOT / 'bags')
REGENERATE = 'regenerate with: python -m ea_nav_ros.replay --make-golden'


@pytest.fixture(autouse=True)
def _domain(monkeypatch):
    monkeypatch.setenv('ROS_DOMAIN_ID', '43')
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')


def test_there_are_bags_and_each_has_a_golden_file():
    assert BAGS, 'no rosbag2 directories under bags/'
    missing = [b.name for b in BAGS if not (GOLDEN / f'{b.name}.json').is_file()]
    assert not missing, f'bags without a golden output: {missing}; {REGENERATE}'


def _cmd_vel_count(bag: Path) -> int:
    with open_bag(bag, ['cmd_vel']) as reader:
        return sum(1 for _ in reader.iter_raw())


@pytest.mark.parametrize('bag', BAGS, ids=[b.name for b in BAGS])
def test_bag_replays_and_matches_its_golden_output(bag, tmp_path, capsys):
    golden = json.loads((GOLDEN / f'{bag.name}.json').read_text())
    out, record = tmp_path / 'out', tmp_path / 'run.json'
    args = [str(bag), '--out', str(out), '--json', str(record)]
    if golden['params_file']:
        args += ['--params', str(ROOT / golden['params_file'])]
    if golden['ros_args']:
        args += ['--ros-args', *golden['ros_args']]
    assert main(args) == 0, capsys.readouterr().err
    summary = capsys.readouterr().out
    assert f'{golden["ticks"]} ticks' in summary
    run = json.loads(record.read_text())
    assert run['checkpoint_sha256'] == golden['checkpoint_sha256'], (
        f'the shipped checkpoint changed since tests/golden/{bag.name}.json was made; {REGENERATE}'
    )
    assert run['ticks'] == golden['ticks']
    assert run['states'] == golden['states']
    assert run['corrections'] == golden['corrections']
    assert len(run['commands']) == len(golden['commands'])
    for got, want in zip(run['commands'], golden['commands'], strict=True):
        assert got[0] == want[0], 'a command was published at another sim time'
        assert got[1] == pytest.approx(want[1], abs=GOLDEN_TOLERANCE), (got, want)
        assert got[2] == pytest.approx(want[2], abs=GOLDEN_TOLERANCE), (got, want)
    assert _cmd_vel_count(out) == golden['ticks']


def test_the_look_around_is_off_in_a_replay_unless_asked_for(tmp_path, capsys):
    # synthetic_corridor's first tick scores below the scan's accept score with the shipped
    # model: with start_scan on it turns in place for the whole (open-loop) recording
    bag = ROOT / 'bags' / 'synthetic_corridor'
    states = {}
    for label, extra in (('default', []), ('on', ['--ros-args', '-p', 'start_scan:=true'])):
        record, out = tmp_path / f'{label}.json', tmp_path / label
        args = [str(bag), '--out', str(out), '--json', str(record), *extra]
        assert main(args) == 0, capsys.readouterr().err
        states[label] = json.loads(record.read_text())['states']
    # by default the node goes from filling its history straight to moving (driving or
    # correcting, whichever the plans ask for), never through the scan
    assert 'scanning' not in states['default']
    assert {'driving', 'correcting'} & set(states['default'])
    assert 'scanning' in states['on']


def test_truncated_input_is_reported_and_what_could_be_read_is_written(tmp_path, capsys):
    source = ROOT / 'bags' / 'synthetic_corridor' / 'synthetic_corridor.mcap'
    truncated = tmp_path / 'cut.mcap'
    data = source.read_bytes()
    truncated.write_bytes(data[: int(len(data) * 0.6)])
    out = tmp_path / 'out'
    code = main(
        [
            str(truncated),
            '--out',
            str(out),
            '--ros-args',
            '-p',
            'max_linear_speed:=0.1',
            '-p',
            'max_angular_speed:=0.3',
        ]
    )
    err = capsys.readouterr().err
    assert code == 2, err
    assert 'corrupt or truncated' in err and 'cut.mcap' in err
    assert out.is_dir() and not Path(f'{out}.partial').exists()
    ticks = _cmd_vel_count(out)
    assert 10 <= ticks < 32  # about 2 of the 3 s could be read
    from geometry_msgs.msg import Twist
    from rclpy.serialization import deserialize_message

    with open_bag(out, ['cmd_vel']) as reader:
        twists = [deserialize_message(d, Twist) for *_, d in reader.iter_raw()]
    assert any(t.linear.x != 0.0 for t in twists)
    assert all(abs(t.linear.x) <= 0.1 + 1e-9 and abs(t.angular.z) <= 0.3 + 1e-9 for t in twists)


def test_realtime_mode_replays_at_the_recording_pace(tmp_path, capsys):
    source = ROOT / 'bags' / 'synthetic_corridor' / 'synthetic_corridor.mcap'
    short = tmp_path / 'short.mcap'
    short.write_bytes(source.read_bytes()[:34000])  # the first 1.4 s
    out = tmp_path / 'out'
    code = main([str(short), '--out', str(out), '--realtime'])
    assert code == 2, capsys.readouterr().err  # still a truncated input
    ticks = _cmd_vel_count(out)
    assert 8 <= ticks <= 20  # about 1.4 s at 10 Hz; wall-clock paced, so not exact


def test_bad_command_lines_exit_3(tmp_path, capsys):
    existing = tmp_path / 'exists'
    existing.mkdir()
    assert main([str(ROOT / 'bags' / 'synthetic_corridor'), '--out', str(existing)]) == 3
    assert main([str(tmp_path / 'nothing'), '--out', str(tmp_path / 'o')]) == 3
    assert main(['--out', str(tmp_path / 'o')]) == 3
    err = capsys.readouterr().err
    assert 'exists already' in err and 'does not exist' in err

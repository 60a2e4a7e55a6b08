"""``ea-nav <command> --help``: every config flag says what it does, from the config class's own
comments, with its default."""

import dataclasses

import pytest

from ea_nav_core.cli import build_parser, field_comments


@dataclasses.dataclass
class _Knobs:
    plain: int = 1
    beside: float = 0.5  # said beside it
    # said above it,
    # over two lines
    above: str = 'x'
    both: bool = True  # above and beside: 100 % of it


def test_field_comments_take_the_lines_above_and_the_comment_beside():
    assert field_comments(_Knobs) == {
        'beside': 'said beside it',
        'above': 'said above it, over two lines',
        'both': 'above and beside: 100 % of it',
    }


@pytest.mark.parametrize(
    'command, flag, text',
    [
        ('rebuild', '--dagger-episodes', 'rollouts per round [default: 200]'),
        ('rebuild', '--extra-data', 'episode directories of earlier runs'),
        ('train', '--hindsight-prob', 'relabelled'),
    ],
)
def test_help_lists_each_flag_with_its_comment_and_default(command, flag, text, capsys):
    with pytest.raises(SystemExit):
        build_parser().parse_args([command, '--help'])
    out = ' '.join(capsys.readouterr().out.split())
    assert flag in out and text in out


def test_top_level_help_lists_every_command(capsys):
    """A bare '%' in a command's help line broke ``ea-nav --help`` (argparse formats it)."""
    with pytest.raises(SystemExit) as done:
        build_parser().parse_args(['--help'])
    assert done.value.code == 0
    out = ' '.join(capsys.readouterr().out.split())
    for command in ('generate', 'train', 'rebuild', 'eval', 'compare', 'average', 'calibrate'):
        assert command in out, command
    assert 'differences with 95 % intervals' in out

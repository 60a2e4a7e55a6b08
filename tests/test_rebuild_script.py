"""``scripts/rebuild_shipped.sh``, the chain that rebuilds the shipped checkpoint: every
``ea-nav`` command it runs parses with the CLI as it is today, and each ``ea-nav rebuild`` run
continues one before it (an 8-hour chain whose typo would show only hours in)."""

import re
import shlex
from pathlib import Path

from ea_nav_core.cli import build_parser

SCRIPT = Path(__file__).resolve().parents[1] / 'scripts' / 'rebuild_shipped.sh'


def _commands() -> list[list[str]]:
    text = SCRIPT.read_text().replace('\\\n', ' ')
    common = re.search(r'^common=\((.*)\)$', text, re.M).group(1)
    commands = []
    for line in text.splitlines():
        line = line.strip()
        if not line.startswith('ea ') or line.startswith('ea()'):
            continue
        line = line.split(' > ')[0].replace('"${common[@]}"', common).replace('$OUT', 'OUT')
        commands.append(shlex.split(line)[1:])
    return commands


def test_every_command_of_the_rebuild_chain_parses_with_the_cli():
    commands = _commands()
    assert [c[0] for c in commands].count('rebuild') >= 8
    assert {c[0] for c in commands} == {'rebuild', 'eval', 'compare'}
    parser = build_parser()
    for argv in commands:
        parser.parse_args(argv)  # argparse exits (the test fails) on an unknown flag or value


def test_each_rebuild_run_continues_an_earlier_one_and_the_evaluation_the_last():
    parser = build_parser()
    parsed = [parser.parse_args(argv) for argv in _commands()]
    runs = [a for a in parsed if a.command == 'rebuild']
    assert not runs[0].init_checkpoint
    for i, run in enumerate(runs[1:], 1):
        earlier = {r.out_dir: r for r in runs[:i]}
        parent = next(d for d in earlier if run.init_checkpoint.startswith(d + '/'))
        assert run.init_checkpoint.endswith('model.safetensors')
        assert run.first_round == earlier[parent].dagger_rounds + 1, run.out_dir
        assert run.dagger_rounds >= run.first_round
        for d in run.extra_data:  # round data of earlier runs of the chain
            assert any(d.startswith(e + '/data/dagger_') for e in earlier), d
    last = runs[-1]
    (evaluation,) = [a for a in parsed if a.command == 'eval']
    assert evaluation.checkpoint == f'{last.out_dir}/model.safetensors'
    assert f'{last.out_dir}/data/dagger_{last.dagger_rounds}' in evaluation.train_data
    assert f'{last.out_dir}/data/expert' in evaluation.train_data
    assert set(last.extra_data) <= set(evaluation.train_data)

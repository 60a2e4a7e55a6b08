"""The rebuild chains (``scripts/rebuild_shipped.sh``, the 8-hour chain that rebuilds the shipped
checkpoint, and ``scripts/rebuild_compact.sh``, the two-hour recipe): every ``ea-nav`` command
they run parses with the CLI as it is today, and each ``ea-nav rebuild`` run continues one
before it (a typo would otherwise show only hours in)."""

import re
import shlex
from pathlib import Path

import pytest

from ea_nav_core.cli import build_parser

SCRIPTS = Path(__file__).resolve().parents[1] / 'scripts'
# script, the fewest ``ea-nav rebuild`` runs it holds
CHAINS = [('rebuild_shipped.sh', 8), ('rebuild_compact.sh', 2)]


def _commands(script: str) -> list[list[str]]:
    text = (SCRIPTS / script).read_text().replace('\\\n', ' ')
    found = re.search(r'^common=\((.*)\)$', text, re.M)
    common = found.group(1) if found else ''
    defaults = re.findall(r'^([A-Z_]+)=\$\{\1:-([^}]*)\}$', text, re.M)
    commands = []
    for line in text.splitlines():
        line = line.strip()
        if not line.startswith('ea ') or line.startswith('ea()'):
            continue
        line = line.split(' > ')[0].replace('"${common[@]}"', common).replace('$OUT', 'OUT')
        for name, default in defaults:  # THREADS=${THREADS:-2}: the value a plain run uses
            line = line.replace(f'"${name}"', default)
        commands.append(shlex.split(line)[1:])
    return commands


@pytest.mark.parametrize(('script', 'runs'), CHAINS)
def test_every_command_of_the_rebuild_chain_parses_with_the_cli(script, runs):
    commands = _commands(script)
    assert [c[0] for c in commands].count('rebuild') >= runs
    assert {c[0] for c in commands} == {'rebuild', 'eval', 'compare'}
    parser = build_parser()
    for argv in commands:
        parser.parse_args(argv)  # argparse exits (the test fails) on an unknown flag or value


@pytest.mark.parametrize('script', [c[0] for c in CHAINS])
def test_each_rebuild_run_continues_an_earlier_one_and_the_evaluation_the_last(script):
    parser = build_parser()
    parsed = [parser.parse_args(argv) for argv in _commands(script)]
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

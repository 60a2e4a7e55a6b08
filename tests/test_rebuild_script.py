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
# the commands a chain may run: runs, single stages, weight means, and the evaluation after
ALLOWED = {'rebuild', 'train', 'average', 'eval', 'compare'}


def _commands(script: str) -> list[list[str]]:
    text = (SCRIPTS / script).read_text().replace('\\\n', ' ')
    arrays = re.findall(r'^([a-z_]+)=\(([^)]*)\)$', text, re.M)  # common=(...), ...
    defaults = re.findall(r'^([A-Z_]+)=\$\{\1:-([^}]*)\}$', text, re.M)
    commands = []
    for line in text.splitlines():
        line = line.strip()
        if not line.startswith('ea ') or line.startswith('ea()'):
            continue
        line = line.split(' > ')[0].replace('$OUT', 'OUT')
        for name, value in arrays:
            line = line.replace(f'"${{{name}[@]}}"', value)
        for name, default in defaults:  # THREADS=${THREADS:-2}: the value a plain run uses
            line = line.replace(f'"${name}"', default)
        commands.append(shlex.split(line)[1:])
    return commands


@pytest.mark.parametrize(('script', 'runs'), CHAINS)
def test_every_command_of_the_rebuild_chain_parses_with_the_cli(script, runs):
    commands = _commands(script)
    assert [c[0] for c in commands].count('rebuild') >= runs
    kinds = {c[0] for c in commands}
    assert {'rebuild', 'eval', 'compare'} <= kinds <= ALLOWED
    parser = build_parser()
    for argv in commands:
        parser.parse_args(argv)  # argparse exits (the test fails) on an unknown flag or value


def _made_from(parsed) -> tuple[list[str], dict[str, set[str]]]:
    """The models the chain writes, in order, and for each the data folders it was last trained
    on (a run's own expert data, views and new round, and the rounds it lists; a mean, its
    inputs')."""
    made, behind = [], {}
    for a in parsed:
        if a.command == 'rebuild':
            model = f'{a.out_dir}/model.safetensors'
            own = {f'{a.out_dir}/data/expert', f'{a.out_dir}/data/dagger_{a.dagger_rounds}'}
            if a.scan_views:  # still views for the look-around, trained on as well
                own.add(f'{a.out_dir}/data/scan_views')
            behind[model] = own | set(a.extra_data)
        elif a.command == 'train':
            assert a.init_from in made, f'{a.out_dir} starts from {a.init_from}, not made before'
            model = f'{a.out_dir}/model.safetensors'
            behind[model] = set(a.data)
        elif a.command == 'average':
            assert len(a.checkpoints) >= 2 and set(a.checkpoints) <= set(made), a.checkpoints
            model = a.out
            behind[model] = set().union(*(behind[c] for c in a.checkpoints))
        else:
            continue
        made.append(model)
    return made, behind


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
    made, behind = _made_from(parsed)
    (evaluation,) = [a for a in parsed if a.command == 'eval']
    assert evaluation.checkpoint == made[-1]  # the last model the chain makes is the one evaluated
    # every data folder behind it keeps its worlds out of the evaluation
    assert behind[made[-1]] <= set(evaluation.train_data), behind[made[-1]] - set(
        evaluation.train_data
    )

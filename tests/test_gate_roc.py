"""ea_nav_core.evaluate.gate_roc: the risk gate's separation apart from its threshold."""

import math

import numpy as np
import pytest

from ea_nav_core.evaluate.gate_roc import gate_roc_markdown, gate_roc_rows, separation


def test_perfect_reversed_and_tied_separation():
    true = np.array([0.1, 0.2, 0.3, 1.0, 2.0, 3.0])  # three high-risk (delta 0.5), three safe
    assert separation(true, true, 0.5)['AUC'] == 1.0
    assert separation(-true, true, 0.5)['AUC'] == 0.0
    assert separation(np.ones(6), true, 0.5)['AUC'] == 0.5  # all tied: half each


def test_auc_and_tpr_at_far_by_hand():
    # risky predictions 0.2, 0.6, 0.9; safe ones 0.4, 0.8, 1.2, 1.5
    pred = np.array([0.2, 0.6, 0.9, 0.4, 0.8, 1.2, 1.5])
    true = np.array([0.1, 0.3, 0.4, 0.7, 0.9, 2.0, 2.5])
    r = separation(pred, true, 0.5, far_targets=(0.0, 0.25, 0.5))
    # pairs ordered right: 0.2 beats 4, 0.6 beats 3, 0.9 beats 2 -> 9 of 12
    assert r['AUC'] == pytest.approx(9 / 12)
    assert (r['n_high'], r['n_safe']) == (3, 4)
    assert r['thr@0'] == 0.4 and r['TPR@0'] == pytest.approx(1 / 3)  # no false alarm allowed
    assert r['thr@0.25'] == 0.8 and r['TPR@0.25'] == pytest.approx(2 / 3)  # one of four
    assert r['thr@0.5'] == 1.2 and r['TPR@0.5'] == 1.0


def test_an_empty_class_gives_nan_not_an_error():
    r = separation(np.array([1.0, 2.0]), np.array([1.0, 2.0]), 0.5)
    assert math.isnan(r['AUC']) and math.isnan(r['TPR@0.03'])


def test_rows_split_recorded_plans_from_risk_trajectories_and_clip_labels():
    dist = np.array([[0.3, 4.0], [5.0, 6.0], [-0.2, 1.0], [0.8, 9.0]])  # (N, H) labels
    pred = np.array([[0.6, 2.0], [2.5, 3.0], [0.1, 1.0], [0.2, 3.0]])
    plan = np.array([True, True, False, False])
    rows = gate_roc_rows(pred, dist, plan, 0.5, 3.0)
    assert rows['recorded plans']['TPR'] == 0.0  # its risky plan predicted 0.6: a miss
    assert rows['risk']['FAR'] == 1.0  # its safe one predicted 0.2: a false alarm
    assert rows['all']['n_high'] == 2 and rows['all']['n_safe'] == 2
    text = gate_roc_markdown({'m.safetensors': rows}, 0.5)
    assert text.count('`m.safetensors`') == 3 and 'recorded plans' in text


def test_cli_scores_the_shipped_checkpoint_on_held_out_episodes(tmp_path, capsys):
    from ea_nav_core.cli import main as cli_main
    from ea_nav_core.sim.episodes import generate_episodes

    episodes = tmp_path / 'heldout'
    generate_episodes(
        episodes, 1, kinds=('hard',), categories=('turtlebot4',), seed=9001, progress=False
    )
    out = tmp_path / 'roc.md'
    args = ['gate-roc', '--test-data', str(episodes), '--work-dir', str(tmp_path / 'w')]
    assert cli_main(args + ['--out', str(out)]) == 0
    text = out.read_text()
    assert 'ea_nav_tiny.safetensors' in text and text.count('| recorded plans |') == 1
    assert '1 held-out episodes' in capsys.readouterr().out
    with pytest.raises(SystemExit, match='no such checkpoint: nothing.safetensors'):
        cli_main(args + ['--checkpoint', 'nothing.safetensors'])

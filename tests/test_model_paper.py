"""EA-Nav paper preset: built once (heavy on CPU); parameter counts, freezing, one forward."""

import pytest
import torch

from ea_nav_core.model import EANav, EANavConfig


@pytest.fixture(scope='module')
def paper():
    torch.manual_seed(0)
    return EANav(EANavConfig.preset('paper')).eval()


def count(module):
    return sum(p.numel() for p in module.parameters())


def test_encoders_are_the_tables_backbones(paper):
    enc = paper.input_encoder
    # DINOv3-S/16 about 21.6 M, ConvNeXt-T (1 input channel, no classifier) about 27.8 M
    assert count(enc.rgb_encoder) == pytest.approx(21.59e6, rel=0.01)
    assert count(enc.depth_encoder) == pytest.approx(27.82e6, rel=0.01)
    assert not any(p.requires_grad for p in enc.rgb_encoder.parameters())  # frozen
    assert all(p.requires_grad for p in enc.depth_encoder.parameters())
    assert len(enc.transformer.blocks) == 6
    assert len(paper.spatial_perception.transformer.blocks) == 3
    assert len(paper.risk_aware_correction.transformer.blocks) == 3


def test_one_forward_has_the_tables_token_layout(paper):
    g = torch.Generator().manual_seed(0)
    rgb = torch.rand(1, 4, 3, 224, 224, generator=g)
    depth = torch.rand(1, 1, 224, 224, generator=g) * 5
    with torch.no_grad():
        feats = paper.encode_frames(rgb)
        depth_tokens = paper.encode_depth(depth)
        context, queries = paper.encode_context(
            feats,
            depth_tokens,
            torch.tensor([[2.0, 0.0]]),
            torch.tensor([[0.34, 0.34, 0.35, 0.015]]),
        )
        assert feats.shape == (1, 4, 16, 384)  # 4 frames x 16 pooled DINOv3 patch tokens
        assert depth_tokens.shape == (1, 64, 384)
        assert context.shape == (1, 130, 384) and queries.shape == (1, 8, 384)
        _, actions, waypoints = paper.predict_actions(queries)
        dist, z_dist = paper.predict_distances(
            context, waypoints, torch.tensor([[0.34, 0.34, 0.35, 0.015]])
        )
        logits = paper.predict_feasibility_logits(context, z_dist, waypoints)
    assert actions.shape == (1, 8, 2) and dist.shape == (1, 8) and logits.shape == (1, 19)
    assert torch.isfinite(logits).all() and torch.isfinite(dist).all()


def test_missing_local_weights_file_is_named(tmp_path):
    cfg = EANavConfig.preset('paper', rgb_weights_path=str(tmp_path / 'dinov3.safetensors'))
    with pytest.raises(ValueError, match='rgb_weights_path'):
        EANav(cfg)

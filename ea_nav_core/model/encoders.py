"""Image encoders: the paper's timm backbones and the tiny preset's small conv nets.

Each encoder maps one image batch (B, C, S, S) to tokens (B, grid^2, out_dim) on a grid x grid
layout (row-major, camera optical frame: rows top to bottom, columns left to right).

Token decisions (the paper gives only the counts):
- DINOv3-S/16 at 224 px: 14 x 14 patch tokens (prefix CLS + 4 register tokens dropped),
  average-pooled to 4 x 4 = 16 tokens of 384 per frame; k = 4 frames give the 64 RGB tokens.
- ConvNeXt-T at 224 px: the stage-3 map (384 ch, 14 x 14) average-pooled to 8 x 8 and the final
  stage-4 map (768 ch, 7 x 7) bilinearly resized to 8 x 8 are concatenated (1152 ch): all of
  ConvNeXt-T is used, and the tokens keep the 14 x 14 stage's spatial detail. The input encoder
  projects 1152 -> 384; 8 x 8 = 64 depth tokens.
"""

from __future__ import annotations

import os

import torch
import torch.nn.functional as F
from torch import nn

__all__ = ['DinoV3RGBEncoder', 'ConvNeXtDepthEncoder', 'TinyConvEncoder', 'build_encoders']


def _load_timm_weights(model: nn.Module, path: str, field: str, in_chans: int) -> None:
    """Load a local timm ``.safetensors`` file; the classifier head is ignored."""
    from safetensors.torch import load_file

    if not os.path.isfile(path):
        raise ValueError(
            f'EANavConfig.{field}: no file at {path!r} (weights load only from a '
            'local .safetensors file; they cannot be downloaded here)'
        )
    state = {
        k: v
        for k, v in load_file(path).items()
        if not k.startswith('head.fc')
        and not k.startswith('head.weight')
        and not k.startswith('head.bias')
    }
    own = model.state_dict()
    for name, tensor in list(state.items()):
        if (
            name in own
            and tensor.ndim == 4
            and own[name].ndim == 4
            and tensor.shape[1] != own[name].shape[1]
            and own[name].shape[1] == in_chans
        ):
            state[name] = tensor.sum(dim=1, keepdim=True)  # RGB stem -> 1-channel depth stem
    missing, unexpected = model.load_state_dict(state, strict=False)
    missing = [k for k in missing if not k.startswith('head')]
    if missing or unexpected:
        raise ValueError(
            f'EANavConfig.{field}: {path!r} does not match the model: missing '
            f'{missing[:5]}, unexpected {unexpected[:5]}'
        )


class DinoV3RGBEncoder(nn.Module):
    """timm ``vit_small_patch16_dinov3`` -> (B, grid^2, 384) pooled patch tokens."""

    def __init__(self, image_size: int, grid: int, weights_path: str | None = None) -> None:
        super().__init__()
        import timm

        self.backbone = timm.create_model(
            'vit_small_patch16_dinov3', pretrained=False, img_size=image_size, num_classes=0
        )
        if weights_path is not None:
            _load_timm_weights(self.backbone, weights_path, 'rgb_weights_path', 3)
        self.grid = grid
        self.patch_grid = image_size // 16
        self.out_dim = self.backbone.embed_dim

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        tokens = self.backbone.forward_features(x)[:, self.backbone.num_prefix_tokens :]
        B, N, C = tokens.shape  # (B, 196, 384) at 224 px
        fmap = tokens.transpose(1, 2).reshape(B, C, self.patch_grid, self.patch_grid)
        return F.adaptive_avg_pool2d(fmap, self.grid).flatten(2).transpose(1, 2)


class ConvNeXtDepthEncoder(nn.Module):
    """timm ``convnext_tiny`` (1 input channel) -> (B, grid^2, 384 + 768) tokens."""

    def __init__(self, grid: int, weights_path: str | None = None) -> None:
        super().__init__()
        import timm

        self.backbone = timm.create_model(
            'convnext_tiny', pretrained=False, in_chans=1, num_classes=0
        )
        if weights_path is not None:
            _load_timm_weights(self.backbone, weights_path, 'depth_weights_path', 1)
        self.grid = grid
        self.out_dim = 384 + 768

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.backbone.stem(x)
        maps = []
        for stage in self.backbone.stages:
            x = stage(x)
            maps.append(x)
        s3 = F.adaptive_avg_pool2d(maps[2], self.grid)  # (B, 384, g, g) from 14 x 14
        s4 = F.interpolate(
            maps[3], size=(self.grid, self.grid), mode='bilinear', align_corners=False
        )  # (B, 768, g, g) from 7 x 7
        return torch.cat([s3, s4], dim=1).flatten(2).transpose(1, 2)


class TinyConvEncoder(nn.Module):
    """Three stride-2 3x3 convs (S -> S/8) with GELU, pooled to grid x grid tokens."""

    def __init__(self, in_chans: int, channels: int, grid: int) -> None:
        super().__init__()
        c = channels
        self.net = nn.Sequential(
            nn.Conv2d(in_chans, c, 3, stride=2, padding=1),
            nn.GELU(),
            nn.Conv2d(c, 2 * c, 3, stride=2, padding=1),
            nn.GELU(),
            nn.Conv2d(2 * c, 2 * c, 3, stride=2, padding=1),
            nn.GELU(),
            nn.Conv2d(2 * c, 2 * c, 1),
        )
        self.grid = grid
        self.out_dim = 2 * c

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return F.adaptive_avg_pool2d(self.net(x), self.grid).flatten(2).transpose(1, 2)


def build_encoders(cfg, load_pretrained: bool = True) -> tuple[nn.Module, nn.Module]:
    """(rgb_encoder, depth_encoder) for ``cfg``; local weight files only if ``load_pretrained``."""
    if cfg.rgb_encoder == 'dinov3_vits16':
        rgb = DinoV3RGBEncoder(
            cfg.image_size, cfg.rgb_grid, cfg.rgb_weights_path if load_pretrained else None
        )
    else:
        rgb = TinyConvEncoder(3, cfg.tiny_encoder_channels, cfg.rgb_grid)
    if cfg.depth_encoder == 'convnext_tiny':
        depth = ConvNeXtDepthEncoder(
            cfg.depth_grid, cfg.depth_weights_path if load_pretrained else None
        )
    else:
        depth = TinyConvEncoder(1, cfg.tiny_encoder_channels, cfg.depth_grid)
    return rgb, depth

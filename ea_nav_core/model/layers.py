"""Building blocks shared by the EA-Nav parts: pre-norm transformer, MLP, attention pooling.

Attention projections are plain ``nn.Linear`` layers (not ``nn.MultiheadAttention``'s packed
weight) so that every matrix multiply can be cast to bf16 or dynamically quantised as one.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

__all__ = ['MLP', 'TransformerBlock', 'Transformer', 'AttentionPool']


class MLP(nn.Sequential):
    """``layers`` Linear layers with GELU between them: in_dim -> hidden ... -> out_dim."""

    def __init__(self, in_dim: int, hidden: int, out_dim: int, layers: int = 2) -> None:
        if layers < 1:
            raise ValueError(f'MLP layers must be >= 1, got {layers}')
        dims = [in_dim] + [hidden] * (layers - 1) + [out_dim]
        mods: list[nn.Module] = []
        for i in range(layers):
            mods.append(nn.Linear(dims[i], dims[i + 1]))
            if i < layers - 1:
                mods.append(nn.GELU())
        super().__init__(*mods)


class Attention(nn.Module):
    def __init__(self, width: int, heads: int, dropout: float) -> None:
        super().__init__()
        self.heads = heads
        self.qkv = nn.Linear(width, 3 * width)
        self.proj = nn.Linear(width, width)
        self.dropout = dropout

    def forward(
        self, x: torch.Tensor, mask: torch.Tensor | None, keep_last: int | None = None
    ) -> torch.Tensor:
        """(B, N, C) -> (B, N, C); with ``keep_last`` = n only the last n rows attend (every
        row is still a key and a value) and (B, n, C) comes back."""
        B, N, C = x.shape
        qkv = self.qkv(x).reshape(B, N, 3, self.heads, C // self.heads).permute(2, 0, 3, 1, 4)
        q, k, v = qkv.unbind(0)  # (B, heads, N, C / heads)
        if keep_last is not None:
            q = q[:, :, -keep_last:]
            mask = None if mask is None else mask[-keep_last:]
        out = F.scaled_dot_product_attention(
            q, k, v, attn_mask=mask, dropout_p=self.dropout if self.training else 0.0
        )
        return self.proj(out.transpose(1, 2).reshape(B, q.shape[2], C))


class TransformerBlock(nn.Module):
    """Pre-norm block: x + Attn(LN(x)), then x + MLP(LN(x))."""

    def __init__(self, width: int, heads: int, mlp_ratio: float, dropout: float) -> None:
        super().__init__()
        self.norm1 = nn.LayerNorm(width)
        self.attn = Attention(width, heads, dropout)
        self.norm2 = nn.LayerNorm(width)
        self.mlp = MLP(width, int(width * mlp_ratio), width, layers=2)
        self.drop = nn.Dropout(dropout)

    def forward(
        self, x: torch.Tensor, mask: torch.Tensor | None = None, keep_last: int | None = None
    ) -> torch.Tensor:
        """``keep_last`` = n: only the last n rows come out (the others are read, not updated)."""
        attended = self.attn(self.norm1(x), mask, keep_last)
        if keep_last is not None:
            x = x[:, -keep_last:]
        x = x + self.drop(attended)
        return x + self.drop(self.mlp(self.norm2(x)))


class Transformer(nn.Module):
    """``layers`` blocks and a final LayerNorm. ``mask`` (N, N) bool: True = may attend.

    ``keep_last`` = n returns only the last n output rows (B, n, d), the same numbers as
    ``forward(x)[:, -n:]``: the last block then computes queries, the output projection and
    the MLP for those rows only (keys and values still for all). Spatial Perception and the
    correction head read only their trajectory / distance rows, so their last block costs
    about a quarter of a full one.
    """

    def __init__(
        self, width: int, heads: int, layers: int, mlp_ratio: float, dropout: float
    ) -> None:
        super().__init__()
        self.blocks = nn.ModuleList(
            TransformerBlock(width, heads, mlp_ratio, dropout) for _ in range(layers)
        )
        self.norm = nn.LayerNorm(width)

    def forward(
        self, x: torch.Tensor, mask: torch.Tensor | None = None, keep_last: int | None = None
    ) -> torch.Tensor:
        if keep_last is not None and not 0 < keep_last <= x.shape[1]:
            raise ValueError(f'keep_last must be in 1..{x.shape[1]}, got {keep_last}')
        last = len(self.blocks) - 1
        for i, block in enumerate(self.blocks):
            x = block(x, mask, keep_last if i == last else None)
        if not self.blocks and keep_last is not None:
            x = x[:, -keep_last:]
        return self.norm(x)


class AttentionPool(nn.Module):
    """A learned query attends over N tokens: (B, N, d) -> (B, d)."""

    def __init__(self, width: int, heads: int) -> None:
        super().__init__()
        self.heads = heads
        self.query = nn.Parameter(torch.zeros(1, 1, width))
        nn.init.trunc_normal_(self.query, std=0.02)
        self.norm = nn.LayerNorm(width)
        self.q = nn.Linear(width, width)
        self.kv = nn.Linear(width, 2 * width)
        self.proj = nn.Linear(width, width)

    def forward(self, tokens: torch.Tensor) -> torch.Tensor:
        B, N, C = tokens.shape
        h = self.heads
        x = self.norm(tokens)
        q = self.q(self.query.expand(B, -1, -1)).reshape(B, 1, h, C // h).transpose(1, 2)
        kv = self.kv(x).reshape(B, N, 2, h, C // h).permute(2, 0, 3, 1, 4)
        out = F.scaled_dot_product_attention(q, kv[0], kv[1])  # (B, h, 1, C / h)
        return self.proj(out.transpose(1, 2).reshape(B, C))

"""EANavConfig: every architecture size, normalisation constant and loss weight of EA-Nav.

``EANavConfig.preset('paper')`` is the appendix architecture table of the paper;
``EANavConfig.preset('tiny')`` keeps every part and ratio at a size that trains on two CPU cores.
The config travels with the weights (JSON in the checkpoint metadata), so a checkpoint is
self-describing.
"""

from __future__ import annotations

import functools
import json
import math
from dataclasses import asdict, dataclass, fields, replace

from ea_nav_core.control import DEFAULT_RISK_THRESHOLD_M

__all__ = ['EANavConfig', 'NUM_CORRECTION_BINS', 'RGB_ENCODERS', 'DEPTH_ENCODERS']

NUM_CORRECTION_BINS = 19  # -45..45 deg every 5 deg (ea_nav_core.correction.BINS_DEG)
RGB_ENCODERS = ('dinov3_vits16', 'tiny_conv')
DEPTH_ENCODERS = ('convnext_tiny', 'tiny_conv')


def _need(cfg, cond: bool, field: str, msg: str) -> None:
    if not cond:
        raise ValueError(f'EANavConfig.{field}: {msg}, got {getattr(cfg, field)!r}')


# (field names, test, message) checked by EANavConfig.__post_init__
_NUMBER_RULES = (
    (
        (
            'image_size',
            'history',
            'horizon',
            'width',
            'heads',
            'encoder_layers',
            'spatial_layers',
            'correction_layers',
            'rgb_grid',
            'depth_grid',
            'tiny_encoder_channels',
            'num_bins',
        ),
        lambda v: isinstance(v, int) and not isinstance(v, bool) and v > 0,
        'must be a positive integer',
    ),
    (
        (
            'frame_interval_s',
            'horizon_dt_s',
            'max_depth_m',
            'goal_scale_m',
            'linear_speed_scale_mps',
            'angular_speed_scale_radps',
            'traj_scale_m',
            'distance_scale_m',
            'max_distance_m',
            'mlp_ratio',
            'distance_huber_beta_m',
            'distance_near_scale_m',
        ),
        lambda v: isinstance(v, (int, float)) and math.isfinite(v) and v > 0,
        'must be a finite number > 0',
    ),
    (
        (
            'action_loss_weight',
            'distance_loss_weight',
            'correction_loss_weight',
            'distance_near_gain',
            'distance_gate_weight',
            'dropout',
            'risk_threshold_m',
        ),
        lambda v: isinstance(v, (int, float)) and math.isfinite(v) and v >= 0,
        'must be a finite number >= 0',
    ),
)
_VECTORS = (
    ('action_dim_weights', 3),
    ('rgb_mean', 3),
    ('rgb_std', 3),
    ('embodiment_mean', 4),
    ('embodiment_scale', 4),
)


# The gate term's logistic temperature, m: a 0.1 m error at the threshold is e^1 in odds.
GATE_TEMPERATURE_M = 0.1
# Fields added after checkpoints were shipped: to_json leaves such a field out while it holds
# its dataclass default, so a file written before the field existed is rewritten (an average, a
# copy) to the same bytes; from_json fills it in from the default.
_LATER_FIELDS = ('distance_gate_weight',)


@dataclass(frozen=True)
class EANavConfig:
    """Architecture and constants. Token layout (paper preset in brackets):

    context = k * rgb_grid^2 RGB tokens [4 * 4x4 = 64] + depth_grid^2 depth tokens [8x8 = 64]
    + 1 goal token + 1 geometry token [= 130], each ``width`` wide [384].
    """

    preset_name: str = 'custom'
    # --- inputs -------------------------------------------------------------------------------
    image_size: int = 224  # px, RGB and depth are resized to image_size x image_size
    history: int = 4  # k, RGB frames I_{t-k+1..t} (the current one included)
    horizon: int = 8  # H, predicted actions / waypoints
    frame_interval_s: float = 0.2  # s between consecutive history frames (by sensor stamp)
    horizon_dt_s: float = 0.2  # s each predicted action lasts
    # --- encoders -----------------------------------------------------------------------------
    rgb_encoder: str = 'dinov3_vits16'  # one of RGB_ENCODERS
    depth_encoder: str = 'convnext_tiny'  # one of DEPTH_ENCODERS
    rgb_weights_path: str | None = None  # local .safetensors of the timm model, optional
    depth_weights_path: str | None = None  # local .safetensors (3-channel stem is summed to 1)
    freeze_rgb_encoder: bool = True  # the paper freezes DINOv3-S
    freeze_depth_encoder: bool = False  # the paper fine-tunes ConvNeXt-T in pretraining
    tiny_encoder_channels: int = 32  # channels of the small conv encoders (tiny preset only)
    rgb_grid: int = 4  # each frame's patch grid is pooled to rgb_grid x rgb_grid tokens
    depth_grid: int = 8  # the depth map becomes depth_grid x depth_grid tokens
    # --- shared transformer sizes ------------------------------------------------------------
    width: int = 384  # d, every token
    heads: int = 6
    mlp_ratio: float = 4.0
    dropout: float = 0.0
    encoder_layers: int = 6  # Input Encoder transformer
    spatial_layers: int = 3  # Spatial Perception transformer
    correction_layers: int = 3  # Risk-Aware Correction transformer
    # --- ablation switches (paper appendix, Table 'Sub-Grad / Uni-Mask') ---------------------
    uni_mask: bool = True  # action queries read the context; the context never reads them
    sub_grad: bool = True  # spatial / correction losses reach the shared context
    use_embodiment_token: bool = True  # False: a learned constant replaces z_m (m-free ablation)
    # --- risk and correction -------------------------------------------------------------------
    num_bins: int = NUM_CORRECTION_BINS
    risk_threshold_m: float = DEFAULT_RISK_THRESHOLD_M  # delta_s
    # --- normalisation constants (copied into buffers; they travel with the weights) -----------
    rgb_mean: tuple[float, float, float] = (0.485, 0.456, 0.406)  # ImageNet, DINOv3 and timm
    rgb_std: tuple[float, float, float] = (0.229, 0.224, 0.225)
    max_depth_m: float = 10.0  # depth is clipped to [0, max_depth_m] and divided by it
    goal_scale_m: float = 5.0  # goal (x, y) base frame is divided by this
    embodiment_mean: tuple[float, float, float, float] = (0.45, 0.35, 0.45, 0.08)  # m, [L,W,H,P]
    embodiment_scale: tuple[float, float, float, float] = (0.3, 0.2, 0.3, 0.08)  # m
    linear_speed_scale_mps: float = 0.5  # v scale for the action head
    angular_speed_scale_radps: float = 1.5  # w scale for the action head
    traj_scale_m: float = 1.0  # waypoint (x, y) read by the heads are divided by this
    distance_scale_m: float = 1.0  # distance head output is multiplied by this
    max_distance_m: float = 3.0  # distance targets are clipped here (far is far)
    # --- loss weights ------------------------------------------------------------------------
    action_loss_weight: float = 1.0
    # weights of the normalised (dx, dy, dyaw) terms of the BC loss. With equal weights turning
    # is ~2 % of the loss on robot data (mean square of the normalised dyaw target 0.011 vs
    # 0.505 for dx), and a policy trained so barely turns; the shipped recipe weights dy and
    # dyaw up (see the model card).
    action_dim_weights: tuple[float, float, float] = (1.0, 1.0, 1.0)
    distance_loss_weight: float = 1.0
    correction_loss_weight: float = 0.5
    distance_huber_beta_m: float = 0.1
    # Spatial Perception's Huber term of a waypoint is weighted 1 + gain * exp(-target / scale):
    # the gate only acts around delta_s and below, where an over-estimate drives into a box
    # (a 2 m error far away and a 0.2 m error at a wall count alike with gain 0, the paper's
    # plain regression). The shipped recipe's stage 2 sets gain 3 (see the model card).
    distance_near_gain: float = 0.0
    distance_near_scale_m: float = 0.5
    # weight of the gate term (losses.gate_loss): a logistic loss on "predicted minimum under
    # risk_threshold_m" against the label's minimum, temperature GATE_TEMPERATURE_M. 0: none
    # (every checkpoint before 2026-12-25, evening; left out of to_json at 0, so their files
    # and the files rebuilt from them keep their bytes)
    distance_gate_weight: float = 0.0

    def __post_init__(self) -> None:
        for names, ok, msg in _NUMBER_RULES:
            for name in names:
                _need(self, ok(getattr(self, name)), name, msg)
        _need(self, self.dropout < 1.0, 'dropout', 'must be below 1')
        self._check_encoders()
        for name, n in _VECTORS:
            value = tuple(float(v) for v in getattr(self, name))
            _need(
                self,
                len(value) == n and all(math.isfinite(v) for v in value),
                name,
                f'must hold {n} finite numbers',
            )
            object.__setattr__(self, name, value)
        _need(self, all(v > 0 for v in self.rgb_std), 'rgb_std', 'must be > 0')
        _need(self, all(v > 0 for v in self.embodiment_scale), 'embodiment_scale', 'must be > 0')
        weights_ok = all(v >= 0 for v in self.action_dim_weights)
        _need(self, weights_ok, 'action_dim_weights', 'must be >= 0')
        for name in ('rgb_weights_path', 'depth_weights_path'):
            value = getattr(self, name)
            _need(
                self,
                value is None or (isinstance(value, str) and value.endswith('.safetensors')),
                name,
                'must be None or a local .safetensors path (pickles are never loaded)',
            )

    def _check_encoders(self) -> None:
        need = functools.partial(_need, self)
        need(self.rgb_encoder in RGB_ENCODERS, 'rgb_encoder', f'choose one of {RGB_ENCODERS}')
        need(
            self.depth_encoder in DEPTH_ENCODERS,
            'depth_encoder',
            f'choose one of {DEPTH_ENCODERS}',
        )
        need(self.width % self.heads == 0, 'width', f'must be divisible by heads={self.heads}')
        need(
            self.num_bins == NUM_CORRECTION_BINS,
            'num_bins',
            f'must be {NUM_CORRECTION_BINS} (ea_nav_core.correction.BINS_DEG)',
        )
        if self.rgb_encoder == 'dinov3_vits16':
            need(self.image_size % 16 == 0, 'image_size', 'must be a multiple of 16 for DINOv3')
            need(
                self.rgb_grid <= self.image_size // 16,
                'rgb_grid',
                f'cannot exceed the {self.image_size // 16} x {self.image_size // 16} patch grid',
            )
        if self.depth_encoder == 'convnext_tiny':
            need(self.image_size % 32 == 0, 'image_size', 'must be a multiple of 32 for ConvNeXt')
        if 'tiny_conv' in (self.rgb_encoder, self.depth_encoder):
            need(
                self.image_size % 8 == 0,
                'image_size',
                'must be a multiple of 8 for the tiny conv encoders',
            )

    # --- derived sizes -------------------------------------------------------------------------
    @property
    def rgb_tokens_per_frame(self) -> int:
        return self.rgb_grid * self.rgb_grid

    @property
    def num_rgb_tokens(self) -> int:
        return self.history * self.rgb_tokens_per_frame

    @property
    def num_depth_tokens(self) -> int:
        return self.depth_grid * self.depth_grid

    @property
    def num_context_tokens(self) -> int:
        """N_c = RGB + depth + goal + geometry tokens."""
        return self.num_rgb_tokens + self.num_depth_tokens + 2

    # --- presets and serialisation -----------------------------------------------------------
    @classmethod
    def preset(cls, name: str, **overrides) -> EANavConfig:
        """'paper' (appendix table) or 'tiny' (CPU-trainable); ``overrides`` replace fields."""
        if name == 'paper':
            base = cls(preset_name='paper')
        elif name == 'tiny':
            # Ratios kept: k=4, H=8, 19 bins, RGB tokens = depth tokens, encoder:spatial:corr
            # layers 2:1:1 (paper 6:3:3), width = 64 heads of 16 (paper 6 heads of 64).
            base = cls(
                preset_name='tiny',
                image_size=64,
                rgb_encoder='tiny_conv',
                depth_encoder='tiny_conv',
                freeze_rgb_encoder=False,
                rgb_grid=2,
                depth_grid=4,
                width=64,
                heads=4,
                encoder_layers=2,
                spatial_layers=1,
                correction_layers=1,
                tiny_encoder_channels=32,
            )
        else:
            raise ValueError(f"unknown EANavConfig preset {name!r}; choose 'paper' or 'tiny'")
        return replace(base, **overrides) if overrides else base

    def to_json(self) -> str:
        data = asdict(self)
        defaults = {f.name: f.default for f in fields(self)}
        for name in _LATER_FIELDS:
            if data[name] == defaults[name]:
                del data[name]
        return json.dumps(data, sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> EANavConfig:
        data = json.loads(text)
        if not isinstance(data, dict):
            raise ValueError('EANavConfig JSON must be an object')
        # tau is not architecture: it lives in the checkpoint metadata (``correction_threshold``,
        # ``policy.resolve_correction_threshold``); older configs also carried an unused copy
        data.pop('correction_threshold', None)
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f'EANavConfig JSON has unknown fields {unknown}')
        for name in (
            'rgb_mean',
            'rgb_std',
            'embodiment_mean',
            'embodiment_scale',
            'action_dim_weights',
        ):
            if name in data:
                data[name] = tuple(data[name])
        return cls(**data)

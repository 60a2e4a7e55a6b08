"""Training configuration for both stages (``ea-nav train`` flags map one to one).

Defaults are the ones used for the shipped tiny checkpoint on two CPU cores; the paper's values
are given in the comments where they differ.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

__all__ = ['TrainConfig', 'STAGES']

STAGES = ('pretrain', 'finetune')


@dataclass
class TrainConfig:
    stage: str = 'pretrain'  # 'pretrain': action branch only; 'finetune': all three losses
    out_dir: str = 'runs/pretrain'
    data: list[str] = field(default_factory=list)  # simulator episode directories
    bags: list[str] = field(default_factory=list)  # rosbag2 directories or .mcap files
    bag_embodiment: list[str] = field(default_factory=list)  # per bag: preset name or L,W,H,P
    bag_category: str = ''  # category name recorded for bag episodes
    # bag fine-tuning (ea_nav_core.data.bag_stream): role=topic maps, a YAML map, a public
    # layout (ea_nav_core.bagtools.layouts), per-bag mount 'tf' | 'H,PITCH_DEG[,FORWARD]',
    # intrinsics 'fx,fy,cx,cy' when the bag has no camera info, the frame cache, dry run
    bag_topic: list[str] = field(default_factory=list)
    bag_topics_yaml: str = ''
    bag_layout: str = ''
    bag_mount: list[str] = field(default_factory=list)
    bag_intrinsics: str = ''
    bag_cache: str = ''  # default: <out_dir>/bag_cache
    dry_run: bool = False  # print what each bag offers (topics, rates, usable frames), stop
    categories: list[str] = field(default_factory=list)  # keep only these (empty: all)
    preset: str = 'tiny'
    depth_grid: int = 0  # depth tokens per side; 0: the preset's (tiny 4, paper 8)
    max_depth_m: float = 0.0  # depth clip and scale of the input, m; 0: the preset's (10)
    action_dim_weights: list[float] = field(default_factory=list)  # (dx, dy, dyaw); []: 1,1,1
    # Spatial Perception's near-obstacle loss gain (EANavConfig.distance_near_gain); None: keep
    # the model's (the preset's 0, or what the --init-from checkpoint stored)
    distance_near_gain: float | None = None
    # weight of Spatial Perception's gate term (EANavConfig.distance_gate_weight, a logistic
    # loss on "predicted minimum < delta_s"); None: keep the model's
    distance_gate_weight: float | None = None
    use_embodiment_token: bool = True  # False: the paper's Fig. 7(b) ablation
    init_from: str = ''  # stage 2 starts from the stage 1 checkpoint (.safetensors)
    freeze_encoders: bool = True  # stage 2 only: RGB and depth encoders frozen (the paper)
    # stage 2 only: train Spatial Perception and Risk-Aware Correction alone; everything the
    # plan comes from (normaliser, input encoder, action head) stays as --init-from has it, so
    # the policy drives the same plans and only the risk gate and the correction change
    heads_only: bool = False
    steps: int = 2000
    batch_size: int = 32  # global over all DDP ranks (paper: 64 pretraining, 32 fine-tuning)
    # 'adamw' (decoupled decay), not 'adam': with Adam's L2 decay added to the gradient, the
    # tiny conv encoders (whose data gradient is small behind their LayerNorm) had their weights
    # driven to zero by Adam's normalised steps (first depth conv |w| 0.17 -> 5e-31 in 4k steps;
    # the old shipped model: 0.0066): every RGB and depth token became a constant and the
    # policy drove blind. The paper's "Adam with weight decay" is kept as the decoupled form.
    optimizer: str = 'adamw'
    lr_max: float = 1e-3  # paper 1e-4 over 500k steps; a few thousand tiny steps need more
    lr_min: float = 1e-4  # paper 1e-5; cosine from lr_max to lr_min
    warmup_steps: int = 50
    weight_decay: float = 1e-4  # paper
    grad_clip: float = 1.0  # max global gradient norm; 0 disables
    action_weight: float = 1.0  # weighted sum of the three stage-2 losses (model config)
    dist_weight: float = 1.0
    corr_weight: float = 0.5
    hindsight_prob: float = 0.5  # fraction of samples whose goal is relabelled (bags: always)
    augment: bool = True  # stage 2: Risk Trajectory Augmentation (False: "w/o Aug")
    risk_fraction: float = 0.8  # stage 2: a frame with risk samples uses one this often
    risk_frame_share: float = 0.5  # stage 2: batch share drawn from frames with risk samples
    label_stride: int = 2  # stage 2: label every n-th frame of each episode
    exact_labels: bool = False  # stage 2, simulator episodes: labels from the true boxes
    max_risk_per_frame: int = 4  # cap of augmented risk samples kept per source frame
    # stage 2: clearance a correction bin's path must keep to be labelled feasible, m
    # (RiskAugmentConfig.feasible_clearance_m; 0: collision-free, the paper's rule)
    feasible_clearance_m: float = 0.0
    seed: int = 0
    device: str = 'cpu'
    threads: int = 2  # torch intra-op threads per process
    log_every: int = 10
    ckpt_every: int = 250  # resumable state saved every n steps and at the end
    stop_after: int = 0  # stop (saving the resumable state) after this many steps; 0: never
    resume: bool = False
    progress: bool = True

    def __post_init__(self) -> None:
        if self.stage not in STAGES:
            raise ValueError(f'train.stage must be one of {STAGES}, got {self.stage!r}')
        for name in ('steps', 'batch_size', 'log_every', 'ckpt_every', 'threads'):
            if getattr(self, name) < 1:
                raise ValueError(f'train.{name} must be >= 1, got {getattr(self, name)}')
        if not 0.0 <= self.hindsight_prob <= 1.0:
            raise ValueError(f'train.hindsight_prob must be in [0, 1], got {self.hindsight_prob}')
        if not 0.0 <= self.risk_fraction <= 1.0:
            raise ValueError(f'train.risk_fraction must be in [0, 1], got {self.risk_fraction}')
        if self.action_dim_weights and len(self.action_dim_weights) != 3:
            raise ValueError(
                'train.action_dim_weights needs 3 numbers (dx, dy, dyaw), got '
                f'{self.action_dim_weights}'
            )
        if self.depth_grid < 0:
            raise ValueError(f'train.depth_grid must be >= 0, got {self.depth_grid}')
        if not self.data and not self.bags:
            raise ValueError('train needs data: give --data DIR (simulator episodes) or --bags')
        if not self.feasible_clearance_m >= 0.0:
            raise ValueError(
                f'train.feasible_clearance_m must be >= 0 m, got {self.feasible_clearance_m}'
            )
        if self.heads_only and (self.stage != 'finetune' or not self.init_from):
            raise ValueError(
                'train.heads_only trains the two heads of a trained policy: it needs '
                '--stage finetune and --init-from (a checkpoint whose plans it keeps)'
            )
        if self.lr_min > self.lr_max:
            raise ValueError(
                f'train.lr_min ({self.lr_min}) must not exceed lr_max ({self.lr_max})'
            )

    def to_dict(self) -> dict:
        return asdict(self)

    def resume_key(self) -> dict:
        """The fields a resumed run must share with the run it continues."""
        skip = {'stop_after', 'resume', 'progress', 'device', 'threads', 'out_dir'}
        skip |= {'dry_run', 'bag_cache'}
        values = self.to_dict()
        # the bag reading options joined later: left out at their defaults, so states saved
        # before they existed still resume
        for name in ('bag_topic', 'bag_topics_yaml', 'bag_layout', 'bag_mount', 'bag_intrinsics'):
            if not values[name]:
                skip.add(name)
        for name in ('distance_near_gain', 'distance_gate_weight'):  # joined later too
            if values[name] is None:
                skip.add(name)
        if not values['feasible_clearance_m']:
            skip.add('feasible_clearance_m')
        if not values['heads_only']:
            skip.add('heads_only')
        return {k: v for k, v in values.items() if k not in skip}

"""DDP: two CPU processes on gloo end a few steps with identical parameters on both ranks."""

import hashlib
import json

import torch
import torch.distributed as dist
import torch.multiprocessing as mp


def _digest(model: torch.nn.Module) -> str:
    h = hashlib.sha1()
    for name, p in sorted(model.state_dict().items()):
        h.update(name.encode())
        h.update(p.detach().cpu().contiguous().numpy().tobytes())
    return h.hexdigest()


def _worker(rank: int, world: int, init_file: str, data: str, out: str, result: str) -> None:
    from ea_nav_core.train import loop
    from ea_nav_core.train.config import TrainConfig
    from ea_nav_core.train.distributed import init_distributed

    torch.set_num_threads(1)
    dist.init_process_group('gloo', init_method=f'file://{init_file}', rank=rank, world_size=world)
    captured = {}
    build = loop.build_model

    def spy(cfg):  # keep a handle on this rank's model to hash it after training
        model, model_cfg = build(cfg)
        captured['model'] = model
        captured['initial'] = _digest(model)
        return model, model_cfg

    loop.build_model = spy
    cfg = TrainConfig(
        stage='pretrain',
        data=[data],
        out_dir=out,
        steps=3,
        batch_size=4,
        warmup_steps=1,
        log_every=1,
        ckpt_every=100,
        threads=1,
        progress=False,
        seed=11,
    )
    summary = loop.train(cfg, init_distributed())
    with open(f'{result}.{rank}', 'w') as f:
        json.dump(
            {
                'initial': captured['initial'],
                'final': _digest(captured['model']),
                'world_size': summary['world_size'],
            },
            f,
        )
    dist.destroy_process_group()


def test_two_gloo_ranks_keep_identical_parameters(tmp_path):
    from ea_nav_core.sim.episodes import generate_episodes

    data = tmp_path / 'episodes'
    generate_episodes(
        data, 2, kinds=('gap',), categories=('go2',), seed=3, image_size=64, progress=False
    )
    result = tmp_path / 'result'
    mp.spawn(
        _worker,
        args=(2, str(tmp_path / 'pg_init'), str(data), str(tmp_path / 'run'), str(result)),
        nprocs=2,
        join=True,
    )
    r0 = json.loads((tmp_path / 'result.0').read_text())
    r1 = json.loads((tmp_path / 'result.1').read_text())
    assert r0['world_size'] == r1['world_size'] == 2
    assert r0['initial'] == r1['initial']  # same seed, same start
    assert r0['final'] == r1['final']  # gradients were all-reduced every step
    assert r0['final'] != r0['initial']  # and the steps did change the weights
    assert (tmp_path / 'run' / 'model.safetensors').exists()  # written by rank 0 only

"""Decode time of a 640x480 frame relative to copying its bytes once, in the same run.

    python benchmarks/decode_throughput.py [--repeats 300]

For each message kind (rclpy, rosbags) and encoding, prints the median decode time and its
ratio to ``np.frombuffer(data, np.uint8).copy()`` of the same bytes (target: within 3x).
"""

import argparse
import platform
import time

import numpy as np
from rosbags.typesys import Stores, get_typestore

import msg_adapters as ma

HEIGHT, WIDTH = 480, 640


def _median_s(fn, repeats: int) -> float:
    for _ in range(10):
        fn()
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - start)
    return float(np.median(samples))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeats', type=int, default=300)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (HEIGHT, WIDTH, 3), dtype=np.uint8)
    depth_m = rng.uniform(0.2, 8.0, (HEIGHT, WIDTH)).astype(np.float32)
    typestore = get_typestore(Stores.ROS2_JAZZY)
    print(f'machine: {platform.processor() or platform.machine()}, numpy {np.__version__}')
    print(f'{"kind":8} {"encoding":9} {"decode_us":>10} {"copy_us":>8} {"ratio":>6}')
    for kind, types in (('rclpy', None), ('rosbags', typestore)):
        frames = [
            ('rgb8', ma.rgb_to_image(rgb, 0, 'cam', 'rgb8', types), ma.image_to_rgb),
            ('bgr8', ma.rgb_to_image(rgb, 0, 'cam', 'bgr8', types), ma.image_to_rgb),
            ('16UC1', ma.depth_to_image(depth_m, 0, 'cam', '16UC1', types), ma.image_to_depth),
            ('32FC1', ma.depth_to_image(depth_m, 0, 'cam', '32FC1', types), ma.image_to_depth),
        ]
        for encoding, msg, decode in frames:
            data = msg.data
            decode_s = _median_s(lambda m=msg, f=decode: f(m), args.repeats)
            copy_s = _median_s(lambda d=data: np.frombuffer(d, np.uint8).copy(), args.repeats)
            print(
                f'{kind:8} {encoding:9} {decode_s * 1e6:10.1f} {copy_s * 1e6:8.1f} '
                f'{decode_s / copy_s:6.2f}'
            )


if __name__ == '__main__':
    main()

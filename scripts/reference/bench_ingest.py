"""Python twin of `cotnav bench ingest`: what a Python ingest script does with the same bag, read
with rosbags' AnyReader (ROS1 or ROS2, any storage) and every colour and depth image written as
PNG by OpenCV (cv2.imwrite, its default compression), the encoding spread over a pool of the
same thread count (OpenCV releases the GIL while it encodes). It reads and writes the images
only: no keyframe choice, pose interpolation, tables or cloud fusion, so cotnav's ratio to it
is an upper bound of the work ratio.

    python scripts/reference/bench_ingest.py BAG OUT [--runs 5] [--threads N]
        [--rgb /camera/color/image_raw] [--depth /camera/depth/image_rect_raw]

Prints `opencv VERSION, N threads`, then `ms ingest MEDIAN MIN MAX` (milliseconds over the timed
runs, after one warm-up run) and `bytes PNG` (the PNG bytes one run wrote).
"""
import argparse
import shutil
import statistics
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import cv2
import numpy as np
from rosbags.highlevel import AnyReader


def images(bag: Path, topics):
    """Each (topic, index, image) of the colour and depth topics, deserialised into numpy."""
    with AnyReader([bag]) as reader:
        connections = [c for c in reader.connections if c.topic in topics]
        counts = {}
        for connection, _, raw in reader.messages(connections=connections):
            msg = reader.deserialize(raw, connection.msgtype)
            n = counts.get(connection.topic, 0)
            counts[connection.topic] = n + 1
            channels = {"rgb8": 3, "bgr8": 3, "16UC1": 1}[msg.encoding]
            dtype = np.uint16 if msg.encoding == "16UC1" else np.uint8
            pixels = np.frombuffer(msg.data, dtype=dtype).reshape(msg.height, -1)[:, : msg.width * channels]
            image = pixels.reshape(msg.height, msg.width, channels) if channels > 1 else pixels
            if msg.encoding == "rgb8":
                image = image[:, :, ::-1]
            yield connection.topic, n, np.ascontiguousarray(image)


def ingest(bag: Path, out: Path, topics, pool: ThreadPoolExecutor) -> int:
    out.mkdir(parents=True)
    writes = []
    for topic, n, image in images(bag, topics):
        path = out / f"{'rgb' if topic == topics[0] else 'depth'}-{n:06d}.png"
        writes.append(pool.submit(cv2.imwrite, str(path), image))
    assert all(w.result() for w in writes)
    return sum(p.stat().st_size for p in out.iterdir())


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("bag", type=Path)
    parser.add_argument("out", type=Path)
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--rgb", default="/camera/color/image_raw")
    parser.add_argument("--depth", default="/camera/depth/image_rect_raw")
    args = parser.parse_args()
    cv2.setNumThreads(1)
    topics = [args.rgb, args.depth]
    seconds, written = [], 0
    with ThreadPoolExecutor(args.threads) as pool:
        for run in range(args.runs + 1):
            out = args.out / f"run{run}"
            started = time.perf_counter()
            written = ingest(args.bag, out, topics, pool)
            if run > 0:
                seconds.append(time.perf_counter() - started)
            shutil.rmtree(out)
    print(f"opencv {cv2.__version__}, {args.threads} threads")
    ms = [1e3 * s for s in (statistics.median(seconds), min(seconds), max(seconds))]
    print("ms ingest " + " ".join(f"{v:.3f}" for v in ms))
    print(f"bytes {written}")


if __name__ == "__main__":
    main()

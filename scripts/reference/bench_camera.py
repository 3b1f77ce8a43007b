"""OpenCV twin of `cotnav bench camera`: writes the camera images that `cotnav ingest` converts
(made from one keyframe of a synthetic world) and times OpenCV converting the same bytes, with
the conversion cv_bridge and image_proc use, on the same thread count.

    python scripts/reference/bench_camera.py RGB.png DEPTH.png OUT --intrinsics=FX,FY,CX,CY
                                             --distortion=K1,K2,P1,P2,K3 [--runs 5] [--threads N]

Writes into OUT: bayer_rggb8.bin (the mosaic), yuv422.bin (UYVY), raw.png (the colour image
through the plumb_bob lens, lens.py), raw-depth.png, rvl.bin (compressedDepth `16UC1; rvl` data
of the depth: header, size, stream) and png.bin (the same depth as compressedDepth `png`). Then
prints `opencv VERSION, N threads` and one `ms OP MEDIAN MIN MAX` line per operation
(milliseconds over the timed runs, after one warm-up run):
- bayer: cv2.cvtColor COLOR_BayerBG2RGB (cv_bridge's for bayer_rggb8);
- yuv422: cv2.cvtColor COLOR_YUV2RGB_UYVY;
- rectify-map: cv2.initUndistortRectifyMap (CV_32FC1), once per recording;
- rectify-rgb: cv2.remap INTER_LINEAR of raw.png, the maps made;
- rectify-depth: cv2.remap INTER_NEAREST of raw-depth.png;
- depth-png: cv2.imdecode of the compressedDepth PNG (the transport's other coding; OpenCV reads
  no RVL).
"""
import argparse
import statistics
import sys
import time
from pathlib import Path

import cv2
import numpy as np
from PIL import Image

sys.path.insert(0, str(Path(__file__).resolve().parent))
from dataset_to_bag import bayer, compressed_depth, ycbcr422  # noqa: E402
from lens import Lens  # noqa: E402


def timed(runs: int, f):
    f()
    seconds = []
    for _ in range(runs):
        started = time.perf_counter()
        f()
        seconds.append(time.perf_counter() - started)
    return [1e3 * s for s in (statistics.median(seconds), min(seconds), max(seconds))]


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("rgb", type=Path)
    parser.add_argument("depth", type=Path)
    parser.add_argument("out", type=Path)
    parser.add_argument("--intrinsics", required=True)
    parser.add_argument("--distortion", required=True)
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--threads", type=int, default=0)
    args = parser.parse_args()
    if args.threads:
        cv2.setNumThreads(args.threads)
    rgb = np.asarray(Image.open(args.rgb).convert("RGB"))
    depth = np.asarray(Image.open(args.depth)).astype(np.uint16)
    fx, fy, cx, cy = (float(v) for v in args.intrinsics.split(","))
    d = [float(v) for v in args.distortion.split(",")]
    h, w = depth.shape
    out = args.out
    mosaic = bayer("rggb")(rgb)
    uyvy = ycbcr422("uyvy")(rgb)
    out.joinpath("bayer_rggb8.bin").write_bytes(mosaic.tobytes())
    out.joinpath("yuv422.bin").write_bytes(uyvy.tobytes())
    lens = Lens({"fx": fx, "fy": fy, "cx": cx, "cy": cy}, (h, w), d)
    raw = lens.distort(rgb, "unused", None, depth)
    Image.fromarray(raw).save(out / "raw.png")
    Image.fromarray(lens.raw_depth).save(out / "raw-depth.png")
    out.joinpath("rvl.bin").write_bytes(compressed_depth(depth, np.float32(0.001), "16UC1", "rvl").tobytes())
    png = compressed_depth(depth, np.float32(0.001), "16UC1", "png").tobytes()
    out.joinpath("png.bin").write_bytes(png)

    print(f"opencv {cv2.__version__}, {cv2.getNumThreads()} threads")
    k = lens.k
    maps = lens.rect_maps
    raw_depth = lens.raw_depth
    coded = np.frombuffer(png[12:], dtype=np.uint8)
    for name, f in [
        ("bayer", lambda: cv2.cvtColor(mosaic, cv2.COLOR_BayerBG2RGB)),
        ("yuv422", lambda: cv2.cvtColor(uyvy.reshape(h, w, 2), cv2.COLOR_YUV2RGB_UYVY)),
        ("rectify-map", lambda: cv2.initUndistortRectifyMap(k, lens.d, None, k, (w, h), cv2.CV_32FC1)),
        ("rectify-rgb", lambda: cv2.remap(raw, *maps, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)),
        ("rectify-depth", lambda: cv2.remap(raw_depth, *maps, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT)),
        ("depth-png", lambda: cv2.imdecode(coded, cv2.IMREAD_UNCHANGED)),
    ]:
        median, fastest, slowest = timed(args.runs, f)
        print(f"ms {name} {median:.4f} {fastest:.4f} {slowest:.4f}", flush=True)


if __name__ == "__main__":
    main()

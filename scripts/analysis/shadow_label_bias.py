"""Path labels on shadowed and sunlit concrete, footprint by footprint (docs/suite.md, stop 37).

An SL label image paints each trajectory point's COT over the pixels of the robot's footprint,
so within one keyframe the pixels that share a label value are (about) one footprint. For each
such footprint that covers concrete, this counts how much of it is concrete (gt/class) and how
much of that concrete lies in a cast shadow (gt/shadow), and prints the pixel-weighted mean
label of footprints that are all concrete and of those that reach another terrain, in sun
(under 10 % of their concrete shadowed) and in shadow (over half).

    python scripts/analysis/shadow_label_bias.py WORLD [--labels sl] [--surface 1]
"""

import argparse
import os

import numpy as np
from PIL import Image


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("world", help="a synthetic dataset folder (with gt/class and gt/shadow)")
    parser.add_argument("--labels", default="sl", help="label set folder under labels/")
    parser.add_argument("--surface", type=int, default=1, help="gt/class index (1 = concrete)")
    args = parser.parse_args()
    folder = os.path.join(args.world, "labels", args.labels)
    ids = sorted(f[:-4] for f in os.listdir(folder) if f.endswith(".png") and f[0].isdigit())
    rows = []
    for i in ids:
        label = np.array(Image.open(os.path.join(folder, f"{i}.png"))).astype(np.int64)
        surface = np.array(Image.open(os.path.join(args.world, "gt", "class", f"{i}.png")))
        shadow = np.array(Image.open(os.path.join(args.world, "gt", "shadow", f"{i}.png")))
        for value in np.unique(label[label > 0]):
            footprint = label == value
            on = footprint & (surface == args.surface)
            if on.any():
                shaded = (on & (shadow == 2)).sum()
                rows.append((footprint.sum(), on.sum(), shaded, value / 1000.0))
    n, on, shaded, value = np.array(rows, dtype=float).T
    pure = on / n > 0.99
    shaded_share = shaded / on
    print(f"{args.world}: {len(rows)} footprints on surface {args.surface}")
    for light, lit in [("sun", shaded_share < 0.1), ("shadow", shaded_share > 0.5)]:
        for kind, sel in [("all on it", pure), ("reaching another", ~pure)]:
            s = lit & sel
            mean = np.average(value[s], weights=on[s]) if s.any() else float("nan")
            print(f"  {light:6s} {kind:17s} footprints {int(s.sum()):5d}  pixels {int(on[s].sum()):7d}  mean label {mean:.3f}")


if __name__ == "__main__":
    main()

"""A label set's error against the true COT, in sun and in cast shadow, per terrain
(docs/suite.md, stop 37).

For every keyframe of a synthetic dataset, the labelled pixels of each terrain (gt/class) are
split by gt/shadow into sunlit and shadowed ones; this prints per terrain the share of its
pixels labelled and the mean absolute error of their labels against gt/, in sun and in shadow.

    python scripts/analysis/label_error_by_light.py WORLD [WORLD ...] [--labels sl-sam]
"""

import argparse
import os

import numpy as np
from PIL import Image

TERRAINS = ["asphalt", "concrete", "dirt", "gravel", "short grass", "tall grass"]


def tally(world, labels):
    folder = os.path.join(world, "labels", labels)
    ids = sorted(f[:-4] for f in os.listdir(folder) if f.endswith(".png") and f[0].isdigit())
    # per terrain, per light (sun, shadow): pixels, labelled, absolute error sum
    out = np.zeros((len(TERRAINS), 2, 3))
    for i in ids:
        label = np.array(Image.open(os.path.join(folder, f"{i}.png"))).astype(np.float64) / 1000
        gt = np.array(Image.open(os.path.join(world, "gt", f"{i}.png"))).astype(np.float64) / 1000
        surface = np.array(Image.open(os.path.join(world, "gt", "class", f"{i}.png")))
        shadow = np.array(Image.open(os.path.join(world, "gt", "shadow", f"{i}.png")))
        for t in range(len(TERRAINS)):
            for j, light in enumerate((1, 2)):
                at = (surface == t) & (shadow == light)
                lab = at & (label > 0)
                out[t, j] += (at.sum(), lab.sum(), np.abs(label[lab] - gt[lab]).sum())
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("worlds", nargs="+")
    parser.add_argument("--labels", default="sl-sam")
    args = parser.parse_args()
    for world in args.worlds:
        out = tally(world, args.labels)
        print(f"{world} ({args.labels}): terrain, labelled share sun / shadow, label MAE sun / shadow")
        for t, name in enumerate(TERRAINS):
            (n_sun, l_sun, e_sun), (n_sh, l_sh, e_sh) = out[t]
            if n_sh < 100 or n_sun < 100:
                continue
            mae = lambda e, l: e / l if l else float("nan")
            print(
                f"  {name:12s} {l_sun / n_sun:6.1%} / {l_sh / n_sh:6.1%}   "
                f"{mae(e_sun, l_sun):.3f} / {mae(e_sh, l_sh):.3f}"
            )


if __name__ == "__main__":
    main()

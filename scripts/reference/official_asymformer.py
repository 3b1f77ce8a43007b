"""Reference outputs of the official AsymFormer B0_T for cotnav's parity test.

The official code (Fourier7754/AsymFormer) does not ship with cotnav; point --src at a checkout:

    python scripts/reference/official_asymformer.py --src /path/to/AsymFormer --out DIR
    COTNAV_ASYMFORMER_REFERENCE=DIR cargo test --release -p cotnav-model -- --ignored official_asymformer

Writes DIR/state_dict.pt (B0_T(num_classes=1), ImageNet downloads disabled, random batch-norm
affine parameters and running statistics calibrated on random inputs), DIR/rgb.npy
[2, 3, 64, 96], DIR/depth.npy [2, 1, 64, 96] and DIR/output.npy (eval-mode output), and prints
the parameter count.
"""
import argparse
import os
import sys
import types

import numpy as np
import torch


def official_b0_t(src):
    """The official B0_T with one output class and no pretrained-weight download."""
    sys.path.insert(0, os.path.join(src, "src"))
    sys.path.insert(0, src)
    # Newer checkouts import thop (a FLOP counter the network does not use) at the top; stand
    # in an empty module where it is not installed.
    try:
        import thop  # noqa: F401
    except ImportError:
        sys.modules["thop"] = types.ModuleType("thop")
        sys.modules["thop"].profile = None
    import src.AsymFormer as asym
    import src.convnext as convnext
    make_convnext = convnext.asym_convnext_tiny
    asym.convnext_tiny = lambda pretrained=False, **kw: make_convnext(pretrained=False, **kw)
    asym.load_pretrain2 = lambda net, pretrain_name: net
    return asym.B0_T(num_classes=1)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--src", required=True, help="checkout of Fourier7754/AsymFormer")
    parser.add_argument("--out", required=True)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    torch.manual_seed(args.seed)
    g = torch.Generator().manual_seed(args.seed)
    model = official_b0_t(args.src)
    print("parameters:", sum(p.numel() for p in model.parameters()))
    with torch.no_grad():
        for m in model.modules():
            if isinstance(m, torch.nn.BatchNorm2d):
                m.weight.copy_(torch.rand(m.weight.shape, generator=g) + 0.5)
                m.bias.copy_(torch.rand(m.bias.shape, generator=g) * 0.4 - 0.2)
                m.reset_running_stats()
                m.momentum = None
        model.train()
        for _ in range(3):
            model(torch.randn(2, 3, 64, 96, generator=g), torch.rand(2, 1, 64, 96, generator=g))
        model.eval()
        rgb = torch.randn(2, 3, 64, 96, generator=g)
        depth = torch.rand(2, 1, 64, 96, generator=g)
        out = model(rgb, depth)
    os.makedirs(args.out, exist_ok=True)
    torch.save(model.state_dict(), os.path.join(args.out, "state_dict.pt"))
    for name, t in [("rgb", rgb), ("depth", depth), ("output", out)]:
        np.save(os.path.join(args.out, f"{name}.npy"), t.numpy().astype(np.float32))


if __name__ == "__main__":
    main()

"""PyTorch references for cotnav's model tests (segmentation_models_pytorch and torchvision).

    python scripts/reference/pytorch_models.py smp-unet --encoder resnet18 --out DIR
    python scripts/reference/pytorch_models.py torchvision-resnet --arch resnet18 --out DIR
    python scripts/reference/pytorch_models.py count

smp-unet writes DIR/state_dict.pt (Unet(encoder, encoder_weights=None, in_channels=4, classes=1)
with random batch-norm affine parameters, running statistics calibrated on random inputs, and the
head scaled so outputs look like COT, mean 1 and spread 0.25), DIR/input.npy (float32
[2, 4, H, W]) and DIR/output.npy (the model's eval-mode output, no activation).
torchvision-resnet writes a torchvision ImageNet-layout state dict (3-channel conv1, with fc),
DIR/input.npy [2, 4, H, W] and DIR/features.npy: layer4's output after widening conv1 to four
channels as segmentation_models_pytorch does (channel i takes RGB channel i mod 3, times 3/4).
count prints the parameter counts of the references as JSON (SMP Unets, and the PyTorch twin of
cotnav's nested autoencoder from bench_models.py).
"""
import argparse
import json
import os
import sys

import numpy as np
import torch


def randomise_norms(model, generator, height=64, width=96, channels=4):
    """Random batch-norm affine parameters, and running statistics calibrated on random inputs
    (as a trained network's match its data), so that eval-mode outputs stay of order one."""
    norms = [m for m in model.modules() if isinstance(m, torch.nn.BatchNorm2d)]
    with torch.no_grad():
        for m in norms:
            m.weight.copy_(torch.rand(m.weight.shape, generator=generator) + 0.5)
            m.bias.copy_(torch.rand(m.bias.shape, generator=generator) * 0.4 - 0.2)
            m.reset_running_stats()
            m.momentum = None
        model.train()
        for _ in range(4):
            model(torch.randn(2, channels, height, width, generator=generator))


def smp_unet(args):
    import segmentation_models_pytorch as smp
    torch.manual_seed(args.seed)
    g = torch.Generator().manual_seed(args.seed)
    model = smp.Unet(args.encoder, encoder_weights=None, in_channels=4, classes=1)
    randomise_norms(model, g, args.height, args.width)
    model.eval()
    x = torch.randn(2, 4, args.height, args.width, generator=g)
    with torch.no_grad():
        # Scale the head so the output looks like COT (mean 1, spread 0.25) rather than
        # unit-variance noise; the whole network is still compared.
        y = model(x)
        head = model.segmentation_head[0]
        k = 0.25 / y.std()
        head.weight.mul_(k)
        head.bias.copy_(head.bias * k + (1.0 - y.mean() * k))
        y = model(x)
    os.makedirs(args.out, exist_ok=True)
    torch.save(model.state_dict(), os.path.join(args.out, "state_dict.pt"))
    np.save(os.path.join(args.out, "input.npy"), x.numpy().astype(np.float32))
    np.save(os.path.join(args.out, "output.npy"), y.numpy().astype(np.float32))


def torchvision_resnet(args):
    import torchvision
    torch.manual_seed(args.seed)
    g = torch.Generator().manual_seed(args.seed)
    model = getattr(torchvision.models, args.arch)(weights=None)
    randomise_norms(model, g, args.height, args.width, channels=3)
    model.eval()
    os.makedirs(args.out, exist_ok=True)
    torch.save(model.state_dict(), os.path.join(args.out, "state_dict.pt"))
    w = model.conv1.weight.detach()
    widened = torch.stack([w[:, i % 3] for i in range(4)], dim=1) * (3.0 / 4.0)
    conv1 = torch.nn.Conv2d(4, 64, 7, 2, 3, bias=False)
    conv1.weight = torch.nn.Parameter(widened)
    model.conv1 = conv1
    x = torch.randn(2, 4, args.height, args.width, generator=g)
    with torch.no_grad():
        f = model.relu(model.bn1(model.conv1(x)))
        f = model.layer4(model.layer3(model.layer2(model.layer1(model.maxpool(f)))))
    np.save(os.path.join(args.out, "input.npy"), x.numpy().astype(np.float32))
    np.save(os.path.join(args.out, "features.npy"), f.numpy().astype(np.float32))


def count(_args):
    import segmentation_models_pytorch as smp
    counts = {}
    for encoder in ["resnet18", "resnet34", "resnet50"]:
        m = smp.Unet(encoder, encoder_weights=None, in_channels=4, classes=1)
        counts[f"smp_unet_{encoder}"] = sum(p.numel() for p in m.parameters())
    from bench_models import Autoencoder
    for name, to_l2, to_out in [("tiny", [512, 128, 64, 64], [64, 16, 4]), ("paper", [512, 256, 128, 64], [64, 32, 4])]:
        counts[f"autoencoder_{name}"] = sum(p.numel() for p in Autoencoder(to_l2, to_out).parameters())
    print(json.dumps(counts))


def main():
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest="command", required=True)
    a = sub.add_parser("smp-unet")
    a.add_argument("--encoder", default="resnet18")
    b = sub.add_parser("torchvision-resnet")
    b.add_argument("--arch", default="resnet18")
    for p in (a, b):
        p.add_argument("--out", required=True)
        p.add_argument("--height", type=int, default=64)
        p.add_argument("--width", type=int, default=96)
        p.add_argument("--seed", type=int, default=0)
    sub.add_parser("count")
    args = parser.parse_args()
    {"smp-unet": smp_unet, "torchvision-resnet": torchvision_resnet, "count": count}[args.command](args)


if __name__ == "__main__":
    main()

"""PyTorch twins of `cotnav bench model`: inference ms/frame of segmentation_models_pytorch's Unet
(ResNet-18 at 128x160, ResNet-50 at 480x640) and of a PyTorch copy of cotnav's nested autoencoder,
on this machine's CPU with one thread per core, in the same table layout.

    python scripts/reference/bench_models.py [--runs 3] [--batch 1] [--asymformer-src CHECKOUT]

With --asymformer-src (a checkout of Fourier7754/AsymFormer) the official B0_T is timed too.
"""
import argparse
import os
import sys
import time

import torch
import torchvision


class Autoencoder(torch.nn.Module):
    """cotnav's nested autoencoder: ResNet-18 trunk on 4 channels, stride-2 transposed convs."""

    def __init__(self, to_l2, to_out):
        super().__init__()
        r = torchvision.models.resnet18(weights=None)
        r.conv1 = torch.nn.Conv2d(4, 64, 7, 2, 3, bias=False)
        self.trunk = torch.nn.Sequential(r.conv1, r.bn1, r.relu, r.maxpool, r.layer1, r.layer2, r.layer3, r.layer4)

        def decoder(channels, relu_last):
            layers = []
            for i, (a, b) in enumerate(zip(channels, channels[1:])):
                layers.append(torch.nn.ConvTranspose2d(a, b, 4, 2, 1))
                if i < len(channels) - 2 or relu_last:
                    layers.append(torch.nn.ReLU())
            return torch.nn.Sequential(*layers)

        self.to_l2 = decoder(to_l2, True)
        self.to_out = decoder(to_out, False)

    def forward(self, x):
        return self.to_out(self.to_l2(self.trunk(x)))


def main():
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    parser = argparse.ArgumentParser()
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--batch", type=int, default=1)
    parser.add_argument("--asymformer-src", help="checkout of Fourier7754/AsymFormer")
    args = parser.parse_args()
    import segmentation_models_pytorch as smp
    threads = int(os.environ.get("OMP_NUM_THREADS", os.cpu_count()))
    torch.set_num_threads(threads)
    models = [
        ("unet-resnet", "tiny (ResNet-18)", (128, 160), smp.Unet("resnet18", encoder_weights=None, in_channels=4, classes=1)),
        ("unet-resnet", "paper (ResNet-50)", (480, 640), smp.Unet("resnet50", encoder_weights=None, in_channels=4, classes=1)),
        ("nested-autoencoder", "tiny", (128, 160), Autoencoder([512, 128, 64, 64], [64, 16, 4])),
        ("nested-autoencoder", "paper", (480, 640), Autoencoder([512, 256, 128, 64], [64, 32, 4])),
    ]
    if args.asymformer_src:
        from official_asymformer import official_b0_t
        models.append(("asymformer", "paper (B0_T, official)", (480, 640), official_b0_t(args.asymformer_src)))
    print("| model | config | input | ms/frame | backend |")
    print("|---|---|---|---:|---|")
    for name, config, (h, w), model in models:
        model.eval()
        x = torch.randn(args.batch, 4, h, w)
        inputs = (x[:, :3], x[:, 3:]) if name == "asymformer" else (x,)
        with torch.no_grad():
            model(*inputs)
            start = time.perf_counter()
            for _ in range(args.runs):
                model(*inputs)
            ms = (time.perf_counter() - start) * 1000 / (args.runs * args.batch)
        print(f"| {name} | {config} | {h}x{w} | {ms:.1f} | PyTorch {torch.__version__} CPU, {threads} threads |")


if __name__ == "__main__":
    main()

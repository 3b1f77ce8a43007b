"""PyTorch twin of `cotnav bench train`: ms per training step (forward, masked L1 loss as in the
paper's eq. 2-3, backward, AdamW lr 1e-4 weight decay 0.01) of segmentation_models_pytorch's
Unet on 4 input channels with one ReLU output, the twin of cotnav's U-Net-ResNet (tiny:
ResNet-18, paper: ResNet-50), on a random batch, one thread per core unless OMP_NUM_THREADS.

    python scripts/reference/bench_train.py [--steps 5] [--batch 4] [--height 128] [--width 160]
                                            [--sizes tiny,paper] [--asymformer-src CHECKOUT]

With --asymformer-src (a checkout of Fourier7754/AsymFormer, not shipped with cotnav) the
official B0_T, the twin of cotnav's AsymFormer `paper`, is timed too, as size `asymformer-paper`.

Prints one `ms/step SIZE STEP FORWARD BACKWARD OPTIMIZER STEP_MIN STEP_MAX` line per size
(milliseconds: the median of each phase over the timed steps, then the fastest and slowest
step; read by `cotnav bench train`).
"""
import argparse
import os
import statistics
import time

import segmentation_models_pytorch as smp
import torch

ENCODERS = {"tiny": "resnet18", "paper": "resnet50"}


class AsymFormerCot(torch.nn.Module):
    """The official B0_T on a 4-channel input (RGB, depth) with cotnav's final ReLU."""

    def __init__(self, src):
        super().__init__()
        from official_asymformer import official_b0_t
        self.net = official_b0_t(src)

    def forward(self, x):
        return torch.relu(self.net(x[:, :3], x[:, 3:]))


def step_ms(size, args):
    torch.manual_seed(1)
    if size == "asymformer-paper":
        model = AsymFormerCot(args.asymformer_src)
    else:
        model = torch.nn.Sequential(
            smp.Unet(ENCODERS[size], encoder_weights=None, in_channels=4, classes=1), torch.nn.ReLU()
        )
    model.train()
    optimizer = torch.optim.AdamW(model.parameters(), lr=1e-4, weight_decay=0.01)
    x = torch.randn(args.batch, 4, args.height, args.width)
    label = torch.rand(args.batch, 1, args.height, args.width) * 1.5 + 0.5

    def step():
        started = time.perf_counter()
        optimizer.zero_grad(set_to_none=True)
        prediction = model(x)
        known = (label != 0).float()
        loss = ((prediction - label).abs() * known).sum() / known.sum().clamp(min=1.0)
        loss.item()
        forward = time.perf_counter()
        loss.backward()
        backward = time.perf_counter()
        optimizer.step()
        done = time.perf_counter()
        return [(b - a) * 1e3 for a, b in [(started, done), (started, forward), (forward, backward), (backward, done)]]

    for _ in range(2):
        step()
    steps = [step() for _ in range(max(args.steps, 1))]
    medians = [statistics.median(s[i] for s in steps) for i in range(4)]
    whole = [s[0] for s in steps]
    return medians + [min(whole), max(whole)]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=5)
    parser.add_argument("--batch", type=int, default=4)
    parser.add_argument("--height", type=int, default=128)
    parser.add_argument("--width", type=int, default=160)
    parser.add_argument("--sizes", default="tiny,paper")
    parser.add_argument("--asymformer-src", help="checkout of Fourier7754/AsymFormer")
    args = parser.parse_args()
    torch.set_num_threads(int(os.environ.get("OMP_NUM_THREADS", os.cpu_count())))
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads")
    sizes = args.sizes.split(",") + (["asymformer-paper"] if args.asymformer_src else [])
    for size in sizes:
        times = " ".join(f"{t:.2f}" for t in step_ms(size, args))
        print(f"ms/step {size} {times}", flush=True)


if __name__ == "__main__":
    main()

"""PyTorch twin of `cotnav bench train`: ms per training step (forward, masked L1 loss as in the
paper's eq. 2-3, backward, AdamW lr 1e-4 weight decay 0.01) of segmentation_models_pytorch's
Unet on 4 input channels with one ReLU output, the twin of cotnav's U-Net-ResNet (tiny:
ResNet-18, paper: ResNet-50), on a random batch, one thread per core unless OMP_NUM_THREADS.

    python scripts/reference/bench_train.py [--steps 5] [--batch 4] [--height 128] [--width 160]
                                            [--sizes tiny,paper] [--asymformer-src CHECKOUT]
                                            [--device cpu|cuda|cuda:N] [--serve]

On a CUDA device every phase ends when the device has finished its kernels (torch_devices.py).

With --asymformer-src (a checkout of Fourier7754/AsymFormer, not shipped with cotnav) the
official B0_T, the twin of cotnav's AsymFormer `paper`, is timed too, as size `asymformer-paper`.

Prints one `ms/step SIZE STEP FORWARD BACKWARD OPTIMIZER STEP_MIN STEP_MAX` line per size
(milliseconds: the median of each phase over the timed steps, then the fastest and slowest
step; read by `cotnav bench train`). The phases end where cotnav's do: forward at the loss read
back, backward at the gradients, optimiser after AdamW's step and the gradients' release (cotnav
drops them in its optimiser's step).

With --serve it times what it is asked on stdin instead, one `SIZE STEPS` line at a time,
answering each with its `ms/step` line (or `none SIZE` for a size it has no twin of): `cotnav
bench train` asks in rounds between its own steps, so both sides are timed close together. A
network is built, with its optimiser, and warmed up (two steps) when first asked for, and trained
on from there while it is asked for again; the process ends at the end of its input.
"""
import argparse
import os
import statistics
import sys
import time

import segmentation_models_pytorch as smp
import torch

from torch_devices import sync, torch_device

ENCODERS = {"tiny": "resnet18", "paper": "resnet50"}


class AsymFormerCot(torch.nn.Module):
    """The official B0_T on a 4-channel input (RGB, depth) with cotnav's final ReLU."""

    def __init__(self, src):
        super().__init__()
        from official_asymformer import official_b0_t
        self.net = official_b0_t(src)

    def forward(self, x):
        return torch.relu(self.net(x[:, :3], x[:, 3:]))


def trainer(size, args):
    """A function timing one training step (ms: whole step, forward, backward, optimiser) of the
    twin of `size`, after two warm-up steps."""
    torch.manual_seed(1)
    if size == "asymformer-paper":
        model = AsymFormerCot(args.asymformer_src)
    else:
        model = torch.nn.Sequential(
            smp.Unet(ENCODERS[size], encoder_weights=None, in_channels=4, classes=1), torch.nn.ReLU()
        )
    model.to(args.device).train()
    optimizer = torch.optim.AdamW(model.parameters(), lr=1e-4, weight_decay=0.01)
    x = torch.randn(args.batch, 4, args.height, args.width).to(args.device)
    label = (torch.rand(args.batch, 1, args.height, args.width) * 1.5 + 0.5).to(args.device)

    def step():
        sync(args.device)
        started = time.perf_counter()
        prediction = model(x)
        known = (label != 0).float()
        loss = ((prediction - label).abs() * known).sum() / known.sum().clamp(min=1.0)
        loss.item()
        forward = time.perf_counter()
        loss.backward()
        sync(args.device)
        backward = time.perf_counter()
        optimizer.step()
        # The gradients are freed in the optimiser's phase, where cotnav drops its own.
        optimizer.zero_grad(set_to_none=True)
        sync(args.device)
        done = time.perf_counter()
        return [(b - a) * 1e3 for a, b in [(started, done), (started, forward), (forward, backward), (backward, done)]]

    for _ in range(2):
        step()
    return step


def step_line(size, step, steps):
    """The `ms/step` line of `steps` timed steps: the median of each phase, the fastest and the
    slowest step."""
    times = [step() for _ in range(max(steps, 1))]
    medians = [statistics.median(s[i] for s in times) for i in range(4)]
    whole = [s[0] for s in times]
    return f"ms/step {size} " + " ".join(f"{t:.2f}" for t in medians + [min(whole), max(whole)])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=5)
    parser.add_argument("--batch", type=int, default=4)
    parser.add_argument("--height", type=int, default=128)
    parser.add_argument("--width", type=int, default=160)
    parser.add_argument("--sizes", default="tiny,paper")
    parser.add_argument("--asymformer-src", help="checkout of Fourier7754/AsymFormer")
    parser.add_argument("--device", default="cpu", help="cpu, cuda or cuda:N")
    parser.add_argument("--serve", action="store_true", help="time the sizes asked for on stdin")
    args = parser.parse_args()
    args.device = torch_device(args.device)
    torch.set_num_threads(int(os.environ.get("OMP_NUM_THREADS", os.cpu_count())))
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads", flush=True)
    known = set(ENCODERS) | ({"asymformer-paper"} if args.asymformer_src else set())
    if args.serve:
        built = {}
        for request in sys.stdin:
            size, steps = request.split()
            if size not in known:
                print(f"none {size}", flush=True)
                continue
            if size not in built:
                built.clear()
                built[size] = trainer(size, args)
            print(step_line(size, built[size], int(steps)), flush=True)
        return
    sizes = args.sizes.split(",") + (["asymformer-paper"] if args.asymformer_src else [])
    for size in sizes:
        print(step_line(size, trainer(size, args), args.steps), flush=True)


if __name__ == "__main__":
    main()

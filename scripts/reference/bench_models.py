"""PyTorch twins of `cotnav bench model`: inference ms/frame of segmentation_models_pytorch's Unet
(ResNet-18 at 128x160, ResNet-50 at 480x640) and of a PyTorch copy of cotnav's nested autoencoder,
on this machine's CPU with one thread per core unless OMP_NUM_THREADS: `cotnav bench model`
runs it beside its own networks on its own thread count.

    python scripts/reference/bench_models.py [--runs 5] [--batch 1] [--sizes tiny,paper]
                                             [--asymformer-src CHECKOUT] [--dformer-src CHECKOUT]
                                             [--cmx-src CHECKOUT] [--device cpu|cuda|cuda:N]
                                             [--serve]

With --asymformer-src (a checkout of Fourier7754/AsymFormer) the official B0_T is timed too;
with --dformer-src (VCIP-RGBD/DFormer) the official DFormer-Large and, at 128x160, the official
classes at cotnav's tiny DFormer sizes; with --cmx-src (huaaaliu/RGBX_Semantic_Segmentation)
the official CMX-B2 and tiny CMX (official_dformer_cmx.py builds both).
Prints `torch VERSION, N threads`, then one `ms/frame KIND HEIGHT WIDTH MEDIAN MIN MAX` line per
network (milliseconds per frame over the timed runs, after one warm-up run). On a CUDA device an
inference is timed until the device has finished it (torch_devices.py), as cotnav's is until its
output is read back.

With --serve it times what it is asked on stdin instead, one `KIND SIZE RUNS` line at a time,
answering each with its `ms/frame` line (or `none KIND SIZE` for a network it has no twin of):
`cotnav bench model` asks in rounds between its own runs, so both sides are timed minutes, not
hours, apart. A network is built and warmed up when first asked for and kept while it is asked
for again; the process ends at the end of its input.
"""
import argparse
import os
import sys
import statistics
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
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--sizes", default="tiny,paper")
    parser.add_argument("--batch", type=int, default=1)
    parser.add_argument("--asymformer-src", help="checkout of Fourier7754/AsymFormer")
    parser.add_argument("--dformer-src", help="checkout of VCIP-RGBD/DFormer")
    parser.add_argument("--cmx-src", help="checkout of huaaaliu/RGBX_Semantic_Segmentation")
    parser.add_argument("--device", default="cpu", help="cpu, cuda or cuda:N")
    parser.add_argument("--serve", action="store_true", help="time the networks asked for on stdin")
    args = parser.parse_args()
    from torch_devices import sync, torch_device
    device = torch_device(args.device)
    import segmentation_models_pytorch as smp
    threads = int(os.environ.get("OMP_NUM_THREADS", os.cpu_count()))
    torch.set_num_threads(threads)
    sizes = args.sizes.split(",")
    models = [
        ("unet-resnet", "tiny", (128, 160), lambda: smp.Unet("resnet18", encoder_weights=None, in_channels=4, classes=1)),
        ("unet-resnet", "paper", (480, 640), lambda: smp.Unet("resnet50", encoder_weights=None, in_channels=4, classes=1)),
        ("nested-autoencoder", "tiny", (128, 160), lambda: Autoencoder([512, 128, 64, 64], [64, 16, 4])),
        ("nested-autoencoder", "paper", (480, 640), lambda: Autoencoder([512, 256, 128, 64], [64, 32, 4])),
    ]
    if args.asymformer_src:
        from official_asymformer import official_b0_t
        models.append(("asymformer", "paper", (480, 640), lambda: official_b0_t(args.asymformer_src)))
    for arch, src in [("dformer", args.dformer_src), ("cmx", args.cmx_src)]:
        if src:
            from official_dformer_cmx import official
            models.append((arch, "tiny", (128, 160), lambda a=arch, s=src: official(a, s, "tiny", device)))
            models.append((arch, "paper", (480, 640), lambda a=arch, s=src: official(a, s, "paper", device)))
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads", flush=True)
    built = {}

    def time_network(name, size, runs):
        entry = next(((h, w, make) for n, s, (h, w), make in models if (n, s) == (name, size)), None)
        if entry is None:
            return f"none {name} {size}"
        h, w, make = entry
        if (name, size) not in built:
            built.clear()
            model = make().to(device)
            model.eval()
            x = torch.randn(args.batch, 4, h, w).to(device)
            inputs = (x[:, :3], x[:, 3:]) if name in ("asymformer", "dformer", "cmx") else (x,)
            with torch.no_grad():
                model(*inputs)
            sync(device)
            built[(name, size)] = (model, inputs)
        model, inputs = built[(name, size)]
        times = []
        with torch.no_grad():
            for _ in range(max(runs, 1)):
                start = time.perf_counter()
                model(*inputs)
                sync(device)
                times.append((time.perf_counter() - start) * 1000 / args.batch)
        return f"ms/frame {name} {h} {w} {statistics.median(times):.3f} {min(times):.3f} {max(times):.3f}"

    if args.serve:
        for request in sys.stdin:
            name, size, runs = request.split()
            print(time_network(name, size, int(runs)), flush=True)
        return
    for name, size, _, _ in models:
        if size in sizes:
            print(time_network(name, size, args.runs), flush=True)


if __name__ == "__main__":
    main()

"""PyTorch references for cotnav-kernels' tests (kernels/tests/pytorch_reference.rs).

Writes, as .npy files under --out: for each convolution case its inputs, output and autograd
gradients; five training steps of a BatchNorm2d (inputs, gradients of the first step, running
statistics after the fifth); ten torch.optim.AdamW steps on given gradients; the exact GELU and
its autograd gradient; bilinear resampling (align_corners=False) up, down and mixed, and its
autograd gradient.
"""
import argparse
import os

import numpy as np
import torch
import torch.nn.functional as F

# (x shape, weight shape, stride, ((top, bottom), (left, right)), dilation, groups, bias):
# the cases of kernels/tests/conv_grad.rs.
CONV_CASES = [
    ((3, 5, 13, 11), (7, 5, 3, 3), (1, 1), ((1, 1), (1, 1)), (1, 1), 1, False),
    ((1, 3, 17, 15), (8, 3, 7, 7), (2, 2), ((3, 3), (3, 3)), (1, 1), 1, False),
    ((3, 6, 9, 10), (4, 6, 1, 1), (2, 2), ((0, 0), (0, 0)), (1, 1), 1, True),
    ((1, 4, 12, 9), (6, 2, 3, 2), (2, 1), ((0, 2), (1, 0)), (2, 1), 2, True),
    ((3, 8, 7, 9), (8, 1, 3, 3), (1, 1), ((1, 1), (1, 1)), (1, 1), 8, False),
    ((1, 5, 6, 6), (3, 5, 1, 1), (1, 1), ((0, 0), (0, 0)), (1, 1), 1, True),
    ((3, 4, 11, 11), (5, 4, 3, 3), (1, 1), ((2, 2), (2, 2)), (2, 2), 1, True),
]


def save(out, name, tensor):
    np.save(os.path.join(out, name + ".npy"), tensor.detach().numpy().astype(np.float32))


def conv(out, rng):
    for i, (xs, ws, stride, ((top, bottom), (left, right)), dilation, groups, bias) in enumerate(CONV_CASES):
        x = torch.tensor(rng.standard_normal(xs), dtype=torch.float32, requires_grad=True)
        w = torch.tensor(rng.standard_normal(ws), dtype=torch.float32, requires_grad=True)
        b = torch.tensor(rng.standard_normal(ws[0]), dtype=torch.float32, requires_grad=True) if bias else None
        y = F.conv2d(F.pad(x, (left, right, top, bottom)), w, b, stride, 0, dilation, groups)
        r = torch.tensor(rng.standard_normal(tuple(y.shape)), dtype=torch.float32)
        (y * r).sum().backward()
        for name, t in [("x", x), ("w", w), ("r", r), ("y", y), ("dx", x.grad), ("dw", w.grad)]:
            save(out, f"conv{i}_{name}", t)
        if bias:
            save(out, f"conv{i}_b", b)
            save(out, f"conv{i}_db", b.grad)


def batch_norm(out, rng):
    bn = torch.nn.BatchNorm2d(5, eps=1e-5, momentum=0.1)
    with torch.no_grad():
        bn.weight.copy_(torch.tensor(rng.normal(1.0, 0.5, 5), dtype=torch.float32))
        bn.bias.copy_(torch.tensor(rng.normal(0.0, 0.5, 5), dtype=torch.float32))
    save(out, "bn_gamma", bn.weight)
    save(out, "bn_beta", bn.bias)
    bn.train()
    for step in range(5):
        x = torch.tensor(rng.normal(0.7, 2.0, (3, 5, 7, 9)), dtype=torch.float32, requires_grad=True)
        r = torch.tensor(rng.standard_normal((3, 5, 7, 9)), dtype=torch.float32)
        bn.zero_grad()
        (bn(x) * r).sum().backward()
        save(out, f"bn_x{step}", x)
        save(out, f"bn_r{step}", r)
        if step == 0:
            save(out, "bn_dx", x.grad)
            save(out, "bn_dgamma", bn.weight.grad)
            save(out, "bn_dbeta", bn.bias.grad)
    save(out, "bn_running_mean", bn.running_mean)
    save(out, "bn_running_var", bn.running_var)


def adamw(out, rng):
    p = torch.tensor(rng.standard_normal((19, 37)), dtype=torch.float32, requires_grad=True)
    save(out, "adamw_p0", p)
    optimizer = torch.optim.AdamW([p], lr=1e-2, betas=(0.9, 0.999), eps=1e-5, weight_decay=0.01)
    for step in range(10):
        g = torch.tensor(rng.standard_normal((19, 37)), dtype=torch.float32)
        save(out, f"adamw_g{step}", g)
        p.grad = g.clone()
        optimizer.step()
    save(out, "adamw_p10", p)


def gelu(out, rng):
    # Normal values and, in the last row, the far tails, where the CDF is 0 or 1 in f32.
    x = rng.normal(0.0, 2.5, (3, 5, 7, 11))
    x[-1, -1, -1] = np.linspace(-12.0, 12.0, 11)
    x = torch.tensor(x, dtype=torch.float32, requires_grad=True)
    y = F.gelu(x, approximate="none")
    r = torch.tensor(rng.standard_normal((3, 5, 7, 11)), dtype=torch.float32)
    (y * r).sum().backward()
    for name, t in [("x", x), ("r", r), ("y", y), ("dx", x.grad)]:
        save(out, f"gelu_{name}", t)


# (x shape, output size): bilinear resampling up, down, and up in one axis and down in the other;
# the cases of kernels/tests/resize.rs.
RESIZE_CASES = [
    ((3, 5, 7, 9), (16, 21)),
    ((2, 4, 20, 30), (7, 11)),
    ((1, 3, 5, 40), (12, 9)),
]


def resize(out, rng):
    for i, (xs, size) in enumerate(RESIZE_CASES):
        x = torch.tensor(rng.standard_normal(xs), dtype=torch.float32, requires_grad=True)
        y = F.interpolate(x, size=size, mode="bilinear", align_corners=False)
        r = torch.tensor(rng.standard_normal(tuple(y.shape)), dtype=torch.float32)
        (y * r).sum().backward()
        for name, t in [("x", x), ("r", r), ("y", y), ("dx", x.grad)]:
            save(out, f"resize{i}_{name}", t)


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", required=True)
    args = parser.parse_args()
    torch.set_num_threads(1)
    rng = np.random.default_rng(7)
    conv(args.out, rng)
    batch_norm(args.out, rng)
    adamw(args.out, rng)
    gelu(args.out, rng)
    resize(args.out, rng)


if __name__ == "__main__":
    main()

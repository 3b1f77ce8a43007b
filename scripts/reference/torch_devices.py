"""The device of a PyTorch twin (`--device cpu|cuda|cuda:N`, as `cotnav bench` passes its own)
and the wait that ends a timed phase on it."""
import sys

import torch


def torch_device(name):
    """The torch device named `name` (cpu, cuda or cuda:N); else the script ends (status 1)
    saying what is wrong."""
    try:
        device = torch.device(name)
    except RuntimeError:
        device = None
    if device is None or device.type not in ("cpu", "cuda"):
        sys.exit(f"{sys.argv[0]}: --device {name}; expected cpu, cuda or cuda:N")
    if device.type == "cuda" and (device.index or 0) >= torch.cuda.device_count():
        sys.exit(f"{sys.argv[0]}: --device {name}: this PyTorch ({torch.__version__}) sees "
                 f"{torch.cuda.device_count()} CUDA device(s)")
    return device


def sync(device):
    """Waits for `device` to finish the kernels it was given: CUDA queues them, so a phase is
    timed until they are done (as cotnav's end with burn's device sync); the CPU runs eagerly."""
    if device.type == "cuda":
        torch.cuda.synchronize(device)

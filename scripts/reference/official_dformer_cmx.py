"""Reference outputs and parameter counts of the official DFormer and CMX for cotnav's tests.

The official code does not ship with cotnav; point --src at a checkout of VCIP-RGBD/DFormer
(--arch dformer) or huaaaliu/RGBX_Semantic_Segmentation (--arch cmx):

    python scripts/reference/official_dformer_cmx.py --arch dformer --src /path/to/DFormer --out DIR
    python scripts/reference/official_dformer_cmx.py --arch cmx --src /path/to/RGBX_Semantic_Segmentation --out DIR

Both repositories import mmcv/mmengine/mmseg helpers (DFormer) or a logger (both) that have
nothing to do with the networks' arithmetic; this script stands in small equivalents of our own
for them (a batch norm by name, mmcv's ConvModule as conv + `bn` + activation, identity drop
path in eval mode, bilinear resize), then builds the networks with the official classes.

Prints the learnable parameter count of the paper configuration, built through the official
`models/builder.py` `EncoderDecoder` with num_classes=1: DFormer-Large with the Hamburger head as
`local_configs/NYUDepthv2/DFormer_Large.py` sets it (decoder "ham", width 512, drop path 0.15,
bn_eps 1e-3); CMX with its default `mit_b2` backbone and MLP decoder of width 512.

Writes DIR/state_dict.pt, DIR/config.json (cotnav's DFormerConfig / CmxConfig of the same
network), DIR/rgb.npy [2, 3, H, W], DIR/depth.npy [2, 1, H, W] and DIR/output.npy (eval mode; H x W 64 x 64 micro, 64 x 96 paper) for `--size micro` (the configuration of cotnav's committed fixture,
model/tests/fixtures/<arch>-micro) or `--size paper` (large; for the ignored paper-size test).
Batch norms get random affine parameters and running statistics calibrated on random inputs.
The Hamburger head's NMF bases, which the official head draws at random in every forward pass,
are drawn once here and saved as `decode_head.hamburger.bases` [C, R], which cotnav keeps with
its weights (see model/src/decoders/ham.rs).
"""
import argparse
import json
import os
import sys
import types
from functools import partial

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F


def stand_ins():
    """Minimal mmcv / mmengine / mmseg / easydict modules for the official DFormer files."""

    def build_norm_layer(cfg, channels):
        assert cfg["type"] in ("BN", "SyncBN"), cfg
        return "bn", nn.BatchNorm2d(channels)

    class ConvModule(nn.Module):
        def __init__(self, in_channels, out_channels, kernel_size, conv_cfg=None, norm_cfg=None,
                     act_cfg=dict(type="ReLU"), **_):
            super().__init__()
            self.conv = nn.Conv2d(in_channels, out_channels, kernel_size, bias=norm_cfg is None)
            if norm_cfg is not None:
                self.bn = build_norm_layer(norm_cfg, out_channels)[1]
            self.act = nn.ReLU() if act_cfg is not None else None

        def forward(self, x):
            x = self.conv(x)
            if hasattr(self, "bn"):
                x = self.bn(x)
            return self.act(x) if self.act is not None else x

    class BaseModule(nn.Module):
        def __init__(self, init_cfg=None):
            super().__init__()

    def resize(x, size=None, mode="nearest", align_corners=None, **_):
        return F.interpolate(x, size, mode=mode, align_corners=align_corners)

    modules = {
        "mmcv": {},
        "mmcv.cnn": {"build_norm_layer": build_norm_layer, "ConvModule": ConvModule},
        "mmcv.cnn.bricks": {},
        "mmcv.cnn.bricks.transformer": {"FFN": None, "build_dropout": lambda cfg: nn.Identity()},
        "mmengine": {},
        "mmengine.model": {},
        "mmengine.model.base_module": {"BaseModule": BaseModule},
        "mmengine.runner": {},
        "mmengine.runner.checkpoint": {"load_state_dict": None},
        "mmseg": {},
        "mmseg.ops": {"resize": resize},
        "easydict": {"EasyDict": dict},
    }
    for name, attrs in modules.items():
        m = types.ModuleType(name)
        m.__path__ = []
        m.__dict__.update(attrs)
        sys.modules[name] = m


class Cfg(dict):
    __getattr__ = dict.get


def encoder_decoder(builder, backbone, head):
    """The official EncoderDecoder around given parts (its encode_decode runs unchanged)."""
    model = builder.EncoderDecoder.__new__(builder.EncoderDecoder)
    nn.Module.__init__(model)
    model.backbone, model.decode_head, model.aux_head = backbone, head, None
    return model


SIZES = {
    # (dims, depths, heads, mlp ratios, head width, NMF rank): cotnav's DFormerConfig::tiny and
    # the fixture's micro configuration.
    "dformer": {
        "tiny": ([16, 32, 64, 128], [1, 1, 2, 1], [1, 1, 2, 4], [4, 4, 4, 4], 64, 16),
        "micro": ([8, 16, 24, 32], [1, 1, 2, 1], [1, 1, 2, 2], [8, 8, 4, 4], 16, 8),
    },
    # (dims, depths, heads, decoder width): cotnav's CmxConfig::tiny and the micro fixture.
    "cmx": {
        "tiny": ([16, 32, 64, 128], [1, 1, 1, 1], [1, 1, 2, 4], 64),
        "micro": ([8, 16, 24, 32], [1, 2, 1, 1], [1, 1, 2, 4], 16),
    },
}


def cotnav_config(arch, size):
    """cotnav's config (burn `Config` JSON) of the network `official(arch, _, size)` builds."""
    if arch == "dformer":
        dims, depths, heads, ratios, width, rank = SIZES["dformer"].get(
            size, ([96, 192, 288, 576], [3, 3, 12, 2], [1, 2, 4, 8], [8, 8, 4, 4], 512, 64))
        encoder = dict(dims=dims, depths=depths, heads=heads, mlp_ratios=ratios,
                       windows=[False, True, True, True])
        return dict(encoder=encoder, head_channels=width, rank=rank, modes=1)
    dims, depths, heads, width = SIZES["cmx"].get(
        size, ([64, 128, 320, 512], [3, 4, 6, 3], [1, 2, 5, 8], 512))
    mit = dict(in_channels=3, dims=dims, heads=heads, sr_ratios=[8, 4, 2, 1], depths=depths)
    return dict(mit=mit, embed_dim=width, modes=1)


def import_official(src):
    """Puts `src` first on the path, with no module of the other repository left imported
    (both have top-level `models` and `utils` packages)."""
    for name in list(sys.modules):
        if name.split(".")[0] in ("models", "utils", "engine"):
            del sys.modules[name]
    sys.path.insert(0, src)
    stand_ins()


def dformer(src, size, device="cpu"):
    import_official(src)
    import models.builder as builder
    import models.decoders.ham_head as ham_head
    import models.encoders.DFormer as official
    from utils.init_func import init_weight

    # The official head draws its NMF bases with `.cuda()`; they are drawn the same way on the
    # device the network runs on.
    ham_head.NMF2D._build_bases = lambda self, B, S, D, R, cuda=False: F.normalize(
        torch.rand((B * S, D, R)), dim=1).to(device)
    bn = dict(type="BN", requires_grad=True)
    if size == "paper":
        cfg = Cfg(backbone="DFormer-Large", decoder="ham", decoder_embed_dim=512, num_classes=1,
                  drop_path_rate=0.15, aux_rate=0.0, bn_eps=1e-3, bn_momentum=0.1,
                  pretrained_model=None)
        return builder.EncoderDecoder(cfg=cfg, norm_layer=nn.BatchNorm2d)
    dims, depths, heads, ratios, width, rank = SIZES["dformer"][size]
    backbone = official.DFormer(dims=dims, depths=depths, num_heads=heads, mlp_ratios=ratios,
                                windows=[0, 7, 7, 7], norm_cfg=bn, drop_path_rate=0.0)
    head = ham_head.LightHamHead(in_channels=dims[1:], num_classes=1, in_index=[1, 2, 3],
                                 norm_cfg=bn, channels=width, ham_channels=width,
                                 ham_kwargs=dict(MD_R=rank))
    init_weight(head, nn.init.kaiming_normal_, nn.BatchNorm2d, 1e-3, 0.1, mode="fan_in",
                nonlinearity="relu")
    return encoder_decoder(builder, backbone, head)


def cmx(src, size):
    import_official(src)
    import models.builder as builder
    import models.decoders.MLPDecoder as mlp
    import models.encoders.dual_segformer as official
    from utils.init_func import init_weight

    if size == "paper":
        cfg = Cfg(backbone="mit_b2", decoder="MLPDecoder", decoder_embed_dim=512, num_classes=1,
                  bn_eps=1e-3, bn_momentum=0.1, pretrained_model=None)
        return builder.EncoderDecoder(cfg=cfg, norm_layer=nn.BatchNorm2d)
    dims, depths, heads, width = SIZES["cmx"][size]
    backbone = official.RGBXTransformer(embed_dims=dims, num_heads=heads, mlp_ratios=[4, 4, 4, 4],
                                        qkv_bias=True, norm_layer=partial(nn.LayerNorm, eps=1e-6),
                                        depths=depths, sr_ratios=[8, 4, 2, 1])
    head = mlp.DecoderHead(in_channels=dims, num_classes=1, norm_layer=nn.BatchNorm2d,
                           embed_dim=width)
    init_weight(head, nn.init.kaiming_normal_, nn.BatchNorm2d, 1e-3, 0.1, mode="fan_in",
                nonlinearity="relu")
    return encoder_decoder(builder, backbone, head)


def official(arch, src, size, device="cpu"):
    """The official network `arch` (dformer or cmx) of `size` (paper, tiny or micro) for `device`,
    one output channel, taking `(rgb [B, 3, H, W], depth [B, 1, H, W])` as cotnav's networks do."""
    model = dformer(src, size, device) if arch == "dformer" else cmx(src, size)
    if arch == "cmx":
        return DepthAsThreeChannels(model)
    return model


class DepthAsThreeChannels(nn.Module):
    """CMX reads depth as three equal channels, as its data loader gives it."""

    def __init__(self, model):
        super().__init__()
        self.model = model

    def forward(self, rgb, depth):
        return self.model(rgb, depth.repeat(1, 3, 1, 1))


def fix_nmf_bases(model, g):
    """Draws the NMF's bases once and makes every forward pass start from them."""
    hams = [m for m in model.modules() if type(m).__name__ == "NMF2D"]
    saved = {}
    for name, m in model.named_modules():
        if type(m).__name__ == "Hamburger":
            channels = m.ham_in.conv.out_channels
            bases = F.normalize(torch.rand((channels, hams[0].R), generator=g), dim=0)
            m.ham.bases_fixed = bases
            m.ham._build_bases = lambda B, S, D, R, cuda=False, b=bases: b.unsqueeze(0).repeat(B * S, 1, 1)
            saved[f"{name}.bases"] = bases
    return saved


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--arch", required=True, choices=["dformer", "cmx"])
    parser.add_argument("--src", required=True, help="checkout of the official repository")
    parser.add_argument("--out")
    parser.add_argument("--size", default="micro", choices=["micro", "tiny", "paper"])
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    torch.manual_seed(args.seed)
    g = torch.Generator().manual_seed(args.seed)
    paper = official(args.arch, args.src, "paper")
    print("paper parameters:", sum(p.numel() for p in paper.parameters()))
    if not args.out:
        return
    model = paper if args.size == "paper" else official(args.arch, args.src, args.size)
    del paper
    extra = fix_nmf_bases(model, g)
    h, w = (64, 64) if args.size == "micro" else (64, 96)
    shape = (2, 1, h, w)
    run = model

    with torch.no_grad():
        for m in model.modules():
            if isinstance(m, nn.BatchNorm2d):
                m.weight.copy_(torch.rand(m.weight.shape, generator=g) + 0.5)
                m.bias.copy_(torch.rand(m.bias.shape, generator=g) * 0.4 - 0.2)
                m.reset_running_stats()
                m.momentum = None
            if isinstance(m, nn.LayerNorm) or type(m).__name__ == "LayerNorm":
                m.weight.copy_(torch.rand(m.weight.shape, generator=g) + 0.5)
                m.bias.copy_(torch.rand(m.bias.shape, generator=g) * 0.4 - 0.2)
        for name, p in model.named_parameters():
            if "layer_scale" in name:
                p.copy_(torch.rand(p.shape, generator=g) * 0.5 + 0.25)
        model.train()
        for _ in range(3):
            run(torch.randn(2, 3, h, w, generator=g), torch.rand(*shape, generator=g))
        model.eval()
        rgb = torch.randn(2, 3, h, w, generator=g)
        depth = torch.rand(*shape, generator=g)
        out = run(rgb, depth)
    print("output", tuple(out.shape), "mean", float(out.mean()), "std", float(out.std()))
    os.makedirs(args.out, exist_ok=True)
    inner = model.model if isinstance(model, DepthAsThreeChannels) else model
    state = {k: v for k, v in inner.state_dict().items() if not k.endswith("num_batches_tracked")}
    state.update(extra)
    torch.save(state, os.path.join(args.out, "state_dict.pt"))
    with open(os.path.join(args.out, "config.json"), "w") as f:
        json.dump(cotnav_config(args.arch, args.size), f, indent=2)
        f.write("\n")
    for name, t in [("rgb", rgb), ("depth", depth), ("output", out)]:
        np.save(os.path.join(args.out, f"{name}.npy"), t.numpy().astype(np.float32))
    print("wrote", args.out, "with", sum(v.numel() for v in state.values()), "values")


if __name__ == "__main__":
    main()

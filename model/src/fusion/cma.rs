//! Cross-Modal Attention (AsymFormer's CMA, "Cross_Atten_Lite_split"): keys and queries from
//! both normalised modalities are interleaved (channel shuffle) and split into two single-head
//! attentions over all pixels, whose values come from the fused features; the result is
//! projected, normalised and added to the fused features.

use burn::module::Module;
use burn::nn::{BatchNormConfig, Linear, LinearConfig};
use burn::tensor::{Device, Tensor};
use cotnav_kernels::{attention, BatchNorm};

/// CMA with `depth_channels` fused/depth inputs and `rgb_channels` RGB inputs.
#[derive(Module, Debug)]
pub struct Cma {
    /// Norm of the depth features.
    pub bn_x1: BatchNorm,
    /// Norm of the RGB features.
    pub bn_x2: BatchNorm,
    /// Keys and queries from depth.
    pub kq1: Linear,
    /// Keys and queries from RGB.
    pub kq2: Linear,
    /// Values from the fused features.
    pub v_conv: Linear,
    /// Output projection.
    pub out_conv: Linear,
    /// Output norm.
    pub bn_last: BatchNorm,
}

impl Cma {
    /// CMA for the given widths (value width depth/4, key width rgb/4 per attention).
    pub fn new(depth_channels: usize, rgb_channels: usize, device: &Device) -> Self {
        let (m1, m2) = (depth_channels / 4, rgb_channels / 4);
        Cma {
            bn_x1: BatchNormConfig::new(depth_channels).init(device).into(),
            bn_x2: BatchNormConfig::new(rgb_channels).init(device).into(),
            kq1: LinearConfig::new(depth_channels, 2 * m2).init(device),
            kq2: LinearConfig::new(rgb_channels, 2 * m2).init(device),
            v_conv: LinearConfig::new(depth_channels, 2 * m1).init(device),
            out_conv: LinearConfig::new(2 * m1, depth_channels).init(device),
            bn_last: BatchNormConfig::new(depth_channels).init(device).into(),
        }
    }

    /// Correlates `fused` with `depth` and `rgb` (all at the same resolution).
    pub fn forward(&self, fused: Tensor<4>, depth: Tensor<4>, rgb: Tensor<4>) -> Tensor<4> {
        let [b, d, h, w] = fused.dims();
        let n = h * w;
        let tokens = |x: Tensor<4>| {
            let c = x.dims()[1];
            x.reshape([b, c, n]).swap_dims(1, 2)
        };
        let kq = Tensor::cat(
            vec![
                self.kq1.forward(tokens(self.bn_x1.forward(depth))),
                self.kq2.forward(tokens(self.bn_x2.forward(rgb))),
            ],
            2,
        );
        let width = kq.dims()[2];
        let m2 = width / 4;
        let kq = kq
            .reshape([b, n, 2, width / 2])
            .swap_dims(2, 3)
            .reshape([b, n, width]);
        let part = |i: usize| kq.clone().narrow(2, i * m2, m2);
        let v = self.v_conv.forward(tokens(fused.clone()));
        let m1 = v.dims()[2] / 2;
        let attend = |k: Tensor<3>, q: Tensor<3>, v: Tensor<3>| {
            let one_head = |x: Tensor<3>| x.unsqueeze_dim::<4>(1);
            attention(
                one_head(q),
                one_head(k),
                one_head(v),
                (m2 as f64).powf(-0.5),
            )
            .squeeze_dim::<3>(1)
        };
        let v1 = attend(part(0), part(1), v.clone().narrow(2, 0, m1));
        let v2 = attend(part(2), part(3), v.narrow(2, m1, m1));
        let out = self.out_conv.forward(Tensor::cat(vec![v1, v2], 2));
        self.bn_last
            .forward(out.swap_dims(1, 2).reshape([b, d, h, w]))
            + fused
    }
}

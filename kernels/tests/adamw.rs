//! The fused AdamW against burn's AdamW: ten steps of the same small network from the same
//! start give bitwise the same parameters, with and without weight decay.

use burn::module::Module;
use burn::nn::{Linear, LinearConfig};
use burn::optim::{AdamWConfig, GradientsParams, ModuleOptimizer};
use burn::tensor::{Device, Distribution, Tensor};
use cotnav_kernels::FusedAdamW;

fn train(mut model: Linear, mut optimizer: ModuleOptimizer, x: &Tensor<2>) -> Vec<f32> {
    for step in 0..10 {
        let loss = model.forward(x.clone()).powi_scalar(2).mean();
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        model = optimizer.step(1e-2 / (1 + step) as f64, model, grads);
    }
    let mut values = model.weight.val().into_data().try_to_vec::<f32>().unwrap();
    values.extend(
        model
            .bias
            .unwrap()
            .val()
            .into_data()
            .try_to_vec::<f32>()
            .unwrap(),
    );
    values
}

#[test]
fn fused_adamw_takes_burns_steps_on_flex() {
    let device = Device::flex().autodiff();
    let model = LinearConfig::new(37, 19).init(&device);
    let x = Tensor::<2>::random([8, 37], Distribution::Normal(0.0, 1.0), &device);
    for decay in [0.0, 0.01] {
        let theirs = train(
            model.clone().fork(&device),
            AdamWConfig::new().with_weight_decay(decay).init(),
            &x,
        );
        let ours = train(
            model.clone().fork(&device),
            FusedAdamW::new(decay).init(),
            &x,
        );
        let start = model.weight.val().into_data().try_to_vec::<f32>().unwrap();
        assert!(
            start.iter().zip(&theirs).any(|(a, b)| a != b),
            "the steps moved nothing"
        );
        let worst = ours
            .iter()
            .zip(&theirs)
            .map(|(a, b)| (a - b).abs() / b.abs().max(1e-3))
            .fold(0.0f32, f32::max);
        assert!(worst == 0.0, "weight decay {decay}: off by {worst}");
    }
}

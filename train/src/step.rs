//! One optimisation step of a COT network: forward, masked MAE (paper eq. 2-3), backward, AdamW.

use crate::batch::Batch;
use crate::loss::masked_mae;
use burn::module::Module;
use burn::optim::{GradientsParams, ModuleOptimizer};
use cotnav_model::CotNetwork;

/// Runs one step on `batch` (whose tensors live on an autodiff device, as the model) at learning
/// rate `lr`; returns the updated model and the step's loss.
pub fn train_step<M: Module + CotNetwork>(
    model: M,
    optimizer: &mut ModuleOptimizer,
    batch: &Batch,
    lr: f64,
) -> (M, f32) {
    let prediction = model.cot(batch.rgb.clone(), batch.depth.clone());
    let loss = masked_mae(prediction, batch.label.clone());
    let value = loss.clone().into_scalar::<f32>();
    let grads = GradientsParams::from_grads(loss.backward(), &model);
    (optimizer.step(lr, model, grads), value)
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::module::Module;
    use burn::optim::AdamWConfig;
    use burn::tensor::Device;
    use cotnav_data::augment::Sample;
    use cotnav_model::asymformer::AsymFormerConfig;

    #[test]
    fn adamw_steps_on_a_fixed_batch_reduce_the_loss() {
        let device = Device::default().autodiff();
        let (w, h) = (64, 32);
        let samples: Vec<Sample> = (0..2)
            .map(|k| Sample {
                width: w,
                height: h,
                rgb: (0..w * h * 3)
                    .map(|i| ((i * 7 + k) % 13) as f32 / 13.0)
                    .collect(),
                depth: (0..w * h).map(|i| 1.0 + (i / w) as f32 * 0.2).collect(),
                label: (0..w * h)
                    .map(|i| if (i % w) < w / 2 { 0.6 } else { 1.4 })
                    .collect(),
            })
            .collect();
        let batch = Batch::from_samples(&samples, 10.0, &device);
        let mut model = crate::trainer::seeded(&device, 7, || {
            let model = AsymFormerConfig::tiny().init(&device);
            let _ = model
                .valid()
                .cot(batch.rgb.clone(), batch.depth.clone())
                .into_data();
            model
        });
        let mut optimizer = AdamWConfig::new().with_weight_decay(0.01).init();
        let mut losses = Vec::new();
        for _ in 0..12 {
            let (m, loss) = train_step(model, &mut optimizer, &batch, 1e-3);
            model = m;
            losses.push(loss);
        }
        assert!(losses.iter().all(|l| l.is_finite()));
        assert!(losses[11] < 0.6 * losses[0], "losses {losses:?}");
    }
}

//! One optimisation step of a COT network: forward, masked loss (paper eq. 2-3), backward, AdamW.

use crate::batch::Batch;
use crate::loss::CotLoss;
use crate::training_loop::descend;
use burn::module::Module;
use burn::optim::ModuleOptimizer;
use cotnav_model::CotNetwork;

/// Runs one step of the paper's masked MAE on `batch` (whose tensors live on an autodiff device,
/// as the model) at learning rate `lr`; returns the updated model and the step's loss.
pub fn train_step<M: Module + CotNetwork>(
    model: M,
    optimizer: &mut ModuleOptimizer,
    batch: &Batch,
    lr: f64,
) -> (M, f32) {
    let loss = cot_loss(&model, batch, CotLoss::Mae);
    descend(model, optimizer, loss, lr)
}

/// The loss of a COT network on `batch`: `loss` of its prediction against the labels.
pub fn cot_loss<M: CotNetwork>(model: &M, batch: &Batch, loss: CotLoss) -> burn::tensor::Tensor<1> {
    shadow_consistent_loss(model, batch, loss, 0.0)
}

/// The loss of a COT network on `batch` with its shadowed copies (if any) held to their
/// originals' prediction with weight `consistency` ([`crate::loss::shadow_consistent`]).
pub fn shadow_consistent_loss<M: CotNetwork>(
    model: &M,
    batch: &Batch,
    loss: CotLoss,
    consistency: f64,
) -> burn::tensor::Tensor<1> {
    crate::loss::shadow_consistent(
        loss,
        model.cot(batch.rgb.clone(), batch.depth.clone()),
        batch.label.clone(),
        batch.shadowed_copies,
        consistency,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::batch::InputLight;
    use crate::samples::Sample;
    use burn::module::Module;
    use burn::tensor::Device;
    use cotnav_kernels::FusedAdamW;
    use cotnav_model::asymformer::AsymFormerConfig;

    /// Two `w` x `h` samples: RGB value `rgb(i, k)` of value index `i` in sample `k`, (depth,
    /// label) `pixel(i)` of pixel `i`.
    fn patterned(
        w: usize,
        h: usize,
        rgb: impl Fn(usize, usize) -> f32,
        pixel: impl Fn(usize) -> (f32, f32),
    ) -> Vec<Sample> {
        (0..2)
            .map(|k| Sample {
                width: w,
                height: h,
                rgb: (0..w * h * 3).map(|i| rgb(i, k)).collect(),
                depth: (0..w * h).map(|i| pixel(i).0).collect(),
                label: (0..w * h).map(|i| pixel(i).1).collect(),
            })
            .collect()
    }

    #[test]
    fn adamw_steps_on_a_fixed_batch_reduce_the_loss() {
        let device = Device::default().autodiff();
        let (w, h) = (64, 32);
        let samples = patterned(
            w,
            h,
            |i, k| ((i * 7 + k) % 13) as f32 / 13.0,
            |i| {
                (
                    1.0 + (i / w) as f32 * 0.2,
                    if (i % w) < w / 2 { 0.6 } else { 1.4 },
                )
            },
        );
        let batch = Batch::from_samples(&samples, 10.0, InputLight::Recorded, &device);
        let mut model = crate::network::seeded(&device, 7, || {
            let model = AsymFormerConfig::tiny().init(&device);
            let _ = model
                .valid()
                .cot(batch.rgb.clone(), batch.depth.clone())
                .into_data();
            model
        });
        let mut optimizer = FusedAdamW::new(0.01).init();
        let mut losses = Vec::new();
        for _ in 0..12 {
            let (m, loss) = train_step(model, &mut optimizer, &batch, 1e-3);
            model = m;
            losses.push(loss);
        }
        assert!(losses.iter().all(|l| l.is_finite()));
        assert!(losses[11] < 0.6 * losses[0], "losses {losses:?}");
    }

    /// LibTorch runs the same network to the same numbers as flex: one U-Net initialised on
    /// flex, copied to LibTorch, three AdamW steps on each.
    #[cfg(feature = "tch")]
    #[test]
    fn tch_trains_like_flex() {
        use burn::module::Module;
        use burn::store::{BurnpackStore, ModuleSnapshot};
        use cotnav_model::UNetResNetConfig;
        let flex = Device::flex().autodiff();
        let tch = crate::backend::device(
            crate::backend::Backend::Tch,
            crate::backend::ComputeDevice::Cpu,
        )
        .unwrap()
        .autodiff();
        let (w, h) = (64, 32);
        let samples = patterned(
            w,
            h,
            |i, k| ((i * 5 + k) % 11) as f32 / 11.0,
            |i| {
                (
                    1.0 + (i % w) as f32 * 0.1,
                    if i % 3 == 0 { 0.0 } else { 0.8 },
                )
            },
        );
        let model = crate::network::seeded(&flex, 3, || {
            let model = UNetResNetConfig::tiny().init(&flex);
            let zeros = |c| burn::tensor::Tensor::<4>::zeros([1, c, h, w], &flex);
            let _ = model.valid().cot(zeros(3), zeros(1)).into_data();
            model
        });
        // The same weights on LibTorch, through a checkpoint file (`fork` would carry the batch
        // norms' running statistics over wrongly).
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("init.bpk");
        let mut store = BurnpackStore::from_file(&path).auto_extension(false);
        model.valid().save_into(&mut store).unwrap();
        let mut copy = crate::network::seeded(&tch, 3, || {
            let copy = UNetResNetConfig::tiny().init(&tch);
            let zeros = |c| burn::tensor::Tensor::<4>::zeros([1, c, h, w], &tch);
            let _ = copy.valid().cot(zeros(3), zeros(1)).into_data();
            copy
        });
        let mut store = BurnpackStore::from_file(&path).auto_extension(false);
        let applied = copy.load_from(&mut store).unwrap();
        assert!(applied.missing.is_empty() && applied.errors.is_empty());
        let evaluate = |model: &cotnav_model::UNetResNet, device: &Device| -> Vec<f32> {
            let batch = Batch::from_samples(&samples, 10.0, InputLight::Recorded, device);
            model
                .valid()
                .cot(batch.rgb.inner(), batch.depth.inner())
                .into_data()
                .try_to_vec()
                .unwrap()
        };
        let (p, q) = (evaluate(&model, &flex), evaluate(&copy, &tch));
        let worst = p
            .iter()
            .zip(&q)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f32::max);
        assert!(worst < 1e-4, "inference differs by up to {worst}");
        let run = |mut model: cotnav_model::UNetResNet, device: &Device| {
            let batch = Batch::from_samples(&samples, 10.0, InputLight::Recorded, device);
            let mut optimizer = FusedAdamW::new(0.01).init();
            let mut losses = Vec::new();
            for _ in 0..3 {
                let (m, loss) = train_step(model, &mut optimizer, &batch, 1e-3);
                model = m;
                losses.push(loss);
            }
            // Evaluation mode uses the batch norms' running statistics.
            (losses, evaluate(&model, device))
        };
        let ((a, p), (b, q)) = (run(model, &flex), run(copy, &tch));
        assert!(a[2] < a[0], "the steps train: {a:?}");
        for (x, y) in a.iter().zip(&b) {
            assert!(
                (x - y).abs() < 1e-3 * x.abs().max(1.0),
                "flex {a:?} vs tch {b:?}"
            );
        }
        // Adam's first steps move each weight by about lr whatever the gradient's size, so
        // float-level differences in small gradients show in the weights: a looser bound.
        let worst = p
            .iter()
            .zip(&q)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f32::max);
        assert!(
            worst < 2e-2,
            "evaluation after training differs by up to {worst}"
        );
    }
}

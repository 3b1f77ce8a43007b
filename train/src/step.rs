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

    /// The values of every parameter's gradient in `grads`, in the module's visiting order.
    #[cfg(feature = "tch")]
    fn gradient_values<M: Module>(model: &M, grads: &burn::optim::GradientsParams) -> Vec<f32> {
        struct Values<'a> {
            grads: &'a burn::optim::GradientsParams,
            values: Vec<f32>,
        }
        impl burn::module::ModuleVisitor for Values<'_> {
            fn visit_float<const D: usize>(
                &mut self,
                param: &burn::module::Param<burn::tensor::Tensor<D>>,
            ) {
                if let Some(grad) = self.grads.get::<D>(param.id) {
                    self.values
                        .extend(grad.into_data().try_to_vec::<f32>().unwrap());
                }
            }
        }
        let mut visitor = Values {
            grads,
            values: Vec::new(),
        };
        model.visit(&mut visitor);
        visitor.values
    }

    /// LibTorch runs the same network to the same numbers as flex: one U-Net initialised on
    /// flex, copied to LibTorch; the same loss and gradients, then three AdamW steps on each.
    ///
    /// The bounds on the gradients and on the steps are what float arithmetic allows, not what
    /// the kernels give: the ReLUs after the batch norms pass or stop a gradient on the sign of
    /// a value within rounding of zero, and one such element changes the gradients of every
    /// layer before it. flex against flex itself, with one input value in seven moved by one
    /// ulp, gives gradients 4e-5 to 1.2e-2 apart (relative L2, eight network seeds) and
    /// LibTorch against flex 9e-5 to 1.6e-2; Adam's steps, which move each weight by about the
    /// learning rate whatever its gradient's size, then part the losses by up to 0.3 % after
    /// three steps. A kernel that computes a wrong gradient is off by far more.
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
        let loss_and_gradients = |model: &cotnav_model::UNetResNet, device: &Device| {
            let batch = Batch::from_samples(&samples, 10.0, InputLight::Recorded, device);
            let loss = cot_loss(model, &batch, CotLoss::Mae);
            let value = loss.clone().into_scalar::<f32>();
            let grads = burn::optim::GradientsParams::from_grads(loss.backward(), model);
            (value, gradient_values(model, &grads))
        };
        let ((a, g), (b, h)) = (
            loss_and_gradients(&model, &flex),
            loss_and_gradients(&copy, &tch),
        );
        assert!((a - b).abs() < 1e-5 * a, "loss: flex {a}, tch {b}");
        assert_eq!(g.len(), h.len());
        let (apart, size) = g.iter().zip(&h).fold((0.0f64, 0.0f64), |(d, n), (x, y)| {
            (d + f64::from(x - y).powi(2), n + f64::from(*x).powi(2))
        });
        let apart = (apart / size).sqrt();
        assert!(apart < 5e-2, "gradients {apart} apart (relative L2)");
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
        assert!(
            a[2] < a[0] && b[2] < b[0],
            "the steps train: flex {a:?}, tch {b:?}"
        );
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).abs() < 1e-2 * x, "flex {a:?} vs tch {b:?}");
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

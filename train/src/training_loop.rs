//! The one training loop of cotnav: the COT networks (paper §III-F, masked MAE, eq. 2-3) and
//! C-SAM's nested autoencoder (§III-D, reconstruction and auxiliary losses) both train through
//! [`run_steps`], each with its own batches, loss and learning rate; what happens after a step
//! (TensorBoard, validation, checkpoints, progress) is the caller's.

use crate::error::{Result, TrainError};
use burn::module::Module;
use burn::optim::{GradientsParams, ModuleOptimizer};
use burn::tensor::Tensor;
use std::ops::Range;

/// What a training differs in.
pub(crate) trait Objective {
    /// The network trained.
    type Model: Module;
    /// What one step learns from.
    type Batch;

    /// The batch of step `step` (0-based).
    fn batch(&mut self, step: usize) -> Result<Self::Batch>;

    /// The loss of `model` on `batch`, a scalar on the model's autodiff device.
    fn loss(&self, model: &Self::Model, batch: &Self::Batch) -> Tensor<1>;

    /// The learning rate of step `step`.
    fn lr(&self, step: usize) -> f64;
}

/// What runs after each step: steps done, the model, the optimizer, the step's loss.
pub(crate) type AfterStep<'a, M> = dyn FnMut(usize, &M, &ModuleOptimizer, f32) -> Result<()> + 'a;

/// One optimisation step on `loss` of `model`: backward, then `optimizer` at `lr`. Returns the
/// updated model and the loss's value.
pub fn descend<M: Module>(
    model: M,
    optimizer: &mut ModuleOptimizer,
    loss: Tensor<1>,
    lr: f64,
) -> (M, f32) {
    let value = loss.clone().into_scalar::<f32>();
    let grads = GradientsParams::from_grads(loss.backward(), &model);
    (optimizer.step(lr, model, grads), value)
}

/// Trains `model` over `steps`: per step the objective's batch and loss, a stop with an error
/// naming the step if the loss is not finite, one [`descend`], then `after(done, &model,
/// &optimizer, loss)` with `done` the number of steps finished.
pub(crate) fn run_steps<O: Objective>(
    objective: &mut O,
    mut model: O::Model,
    optimizer: &mut ModuleOptimizer,
    steps: Range<usize>,
    after: &mut AfterStep<O::Model>,
) -> Result<O::Model> {
    for step in steps {
        let batch = objective.batch(step)?;
        let loss = objective.loss(&model, &batch);
        let lr = objective.lr(step);
        let (updated, value) = descend(model, optimizer, loss, lr);
        if !value.is_finite() {
            return Err(TrainError::Undefined(format!(
                "training diverged at step {}: loss {value}",
                step + 1
            )));
        }
        model = updated;
        after(step + 1, &model, optimizer, value)?;
    }
    Ok(model)
}

//! AdamW (Loshchilov & Hutter; the optimizer of the paper's training, §IV-B) as one fused
//! backend operation per parameter: flex updates parameter and moments in one pass, in place
//! where it owns the buffers; every other backend runs burn's AdamW formula operation by
//! operation, in burn's order. The optimizer state is burn's own `AdamWState`, so checkpoints
//! of runs trained with burn's AdamW resume with this one and back.

use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::tensor::FloatTensor;
use burn::backend::{backend_extension, Autodiff, AutodiffBackend, Backend, Capture, Scalar};
use burn::optim::{AdamWState, AdaptiveMomentumState, LearningRate, ModuleOptimizer, Optimizer};
use burn::tensor::{Device, Tensor};

/// The constants of one AdamW step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdamWStep {
    /// Learning rate.
    pub lr: f64,
    /// Decay of the first moment.
    pub beta_1: f32,
    /// Decay of the second moment.
    pub beta_2: f32,
    /// Added to the square root of the second moment.
    pub epsilon: f32,
    /// Decoupled weight decay (times the learning rate per step).
    pub weight_decay: f32,
    /// Steps taken including this one (the bias correction's exponent).
    pub time: i32,
}

/// The AdamW update of one backend. The default body is burn's AdamW, operation by operation.
#[backend_extension(Autodiff, Flex, LibTorch: cfg(feature = "tch"), Capture)]
pub trait AdamWKernels: Backend {
    /// One step for `param` with gradient `grad` and moments `moment_1`, `moment_2` (zeros
    /// before the first step); returns the new parameter and moments.
    fn adamw_step(
        param: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        moment_1: FloatTensor<Self>,
        moment_2: FloatTensor<Self>,
        step: AdamWStep,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>) {
        reference::<Self>(param, grad, moment_1, moment_2, step)
    }
}

/// burn's AdamW step (`burn::optim::AdamW` with neither AMSGrad nor cautious decay), operation
/// by operation in burn's order, on the primitives of any backend.
pub fn reference<B: Backend>(
    param: FloatTensor<B>,
    grad: FloatTensor<B>,
    moment_1: FloatTensor<B>,
    moment_2: FloatTensor<B>,
    step: AdamWStep,
) -> (FloatTensor<B>, FloatTensor<B>, FloatTensor<B>) {
    let scalar = |v: f64| Scalar::Float(v);
    let (b1, b2) = (step.beta_1, step.beta_2);
    let m = B::float_add(
        B::float_mul_scalar(moment_1, scalar(b1 as f64)),
        B::float_mul_scalar(grad.clone(), scalar((1.0 - b1) as f64)),
    );
    let v = B::float_add(
        B::float_mul_scalar(moment_2, scalar(b2 as f64)),
        B::float_mul_scalar(
            B::float_powi_scalar(grad, 2.into()),
            scalar((1.0 - b2) as f64),
        ),
    );
    let m_hat = B::float_div_scalar(m.clone(), scalar((1f32 - b1.powi(step.time)) as f64));
    let v_hat = B::float_div_scalar(v.clone(), scalar((1f32 - b2.powi(step.time)) as f64));
    let delta = B::float_div(
        m_hat,
        B::float_add_scalar(B::float_sqrt(v_hat), scalar(step.epsilon as f64)),
    );
    let decay = step.lr * step.weight_decay as f64;
    let decayed = if decay == 0.0 {
        param
    } else {
        B::float_mul_scalar(param, scalar(1.0 - decay))
    };
    let param = B::float_sub(decayed, B::float_mul_scalar(delta, scalar(step.lr)));
    (param, m, v)
}

impl AdamWKernels for Capture {}

impl<B: AdamWKernels, C: CheckpointStrategy> AdamWKernels for Autodiff<B, C> {
    fn adamw_step(
        param: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        moment_1: FloatTensor<Self>,
        moment_2: FloatTensor<Self>,
        step: AdamWStep,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>) {
        let [p, g, m, v] = [param, grad, moment_1, moment_2].map(<Self as AutodiffBackend>::inner);
        let (p, m, v) = B::adamw_step(p, g, m, v, step);
        let lift = <Self as AutodiffBackend>::from_inner;
        (lift(p), lift(m), lift(v))
    }
}

/// AdamW with burn's `AdamWConfig` defaults (β₁ 0.9, β₂ 0.999, ε 1e-5) and the given weight
/// decay, on [`AdamWKernels`]: the same updates as burn's AdamW (bitwise on backends that run
/// its formula), in one fused pass on flex.
#[derive(Clone, Debug)]
pub struct FusedAdamW {
    /// Decay of the first moment.
    pub beta_1: f32,
    /// Decay of the second moment.
    pub beta_2: f32,
    /// Added to the square root of the second moment.
    pub epsilon: f32,
    /// Decoupled weight decay.
    pub weight_decay: f32,
}

impl FusedAdamW {
    /// burn's AdamW defaults with this weight decay.
    pub fn new(weight_decay: f32) -> Self {
        FusedAdamW {
            beta_1: 0.9,
            beta_2: 0.999,
            epsilon: 1e-5,
            weight_decay,
        }
    }

    /// The module optimizer that applies it to every parameter.
    pub fn init(self) -> ModuleOptimizer {
        ModuleOptimizer::from(self)
    }
}

impl Optimizer for FusedAdamW {
    type State<const D: usize> = AdamWState<D>;

    fn step<const D: usize>(
        &self,
        lr: LearningRate,
        tensor: Tensor<D>,
        grad: Tensor<D>,
        state: Option<Self::State<D>>,
    ) -> (Tensor<D>, Option<Self::State<D>>) {
        let (moment_1, moment_2, time) = match state {
            Some(s) => (
                s.momentum.moment_1,
                s.momentum.moment_2,
                s.momentum.time + 1,
            ),
            None => (grad.zeros_like(), grad.zeros_like(), 1),
        };
        let step = AdamWStep {
            lr,
            beta_1: self.beta_1,
            beta_2: self.beta_2,
            epsilon: self.epsilon,
            weight_decay: self.weight_decay,
            time: time as i32,
        };
        let (p, m, v) = <burn::backend::Dispatch as AdamWKernels>::adamw_step(
            tensor.into_dispatch(),
            grad.into_dispatch(),
            moment_1.into_dispatch(),
            moment_2.into_dispatch(),
            step,
        );
        let momentum = AdaptiveMomentumState {
            time,
            moment_1: Tensor::from_dispatch(m),
            moment_2: Tensor::from_dispatch(v),
            max_moment_2: None,
        };
        (Tensor::from_dispatch(p), Some(AdamWState { momentum }))
    }

    fn to_device<const D: usize>(mut state: Self::State<D>, device: &Device) -> Self::State<D> {
        state.momentum = state.momentum.to_device(device);
        state
    }
}

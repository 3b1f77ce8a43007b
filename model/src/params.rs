//! Parameter counts as PyTorch reports them (`sum(p.numel() for p in model.parameters())`):
//! learnable tensors only, without batch norms' running statistics, which burn also visits, and
//! without the fixed initial NMF bases of DFormer's Hamburger head (see `decoders::ham`), which
//! the official head draws anew in every forward pass rather than registering.

use burn::module::{Module, ModuleVisitor, Param};
use burn::tensor::Tensor;

#[derive(Default)]
struct LearnableCounter {
    path: Vec<String>,
    count: usize,
}

impl ModuleVisitor for LearnableCounter {
    fn enter_module(&mut self, name: &str, _container_type: &str) {
        self.path.push(name.to_string());
    }

    fn exit_module(&mut self, _name: &str, _container_type: &str) {
        self.path.pop();
    }

    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let fixed = matches!(
            self.path.last().map(String::as_str),
            Some("running_mean" | "running_var" | "bases")
        );
        if !fixed {
            self.count += param.lazy_shape().num_elements();
        }
    }
}

/// Number of learnable parameters of `module`.
pub fn learnable_parameters<M: Module>(module: &M) -> usize {
    let mut counter = LearnableCounter::default();
    module.visit(&mut counter);
    counter.count
}

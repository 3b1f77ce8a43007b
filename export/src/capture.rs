//! Records a module's forward pass as burn's operation graph (burn's `capture` backend): the
//! operations in order, the runtime inputs and outputs, and every parameter's value and path.

use crate::error::ExportError;
use burn::backend::capture::{CaptureBackend, CapturedGraph, TensorId};
use burn::backend::ir::OperationIr;
use burn::module::{Module, ModuleVisitor, Param};
use burn::tensor::{Bool, Device, Int, Tensor};
use std::collections::HashMap;

/// One forward pass as recorded: the graph, initialised values and the parameters' names.
pub struct Captured {
    /// Operations, runtime inputs and outputs.
    pub graph: CapturedGraph,
    /// Module path (`encoder.layer1.0.conv1.weight`) of each parameter tensor.
    pub names: HashMap<TensorId, String>,
}

/// Collects the module path of every parameter on the capture device.
#[derive(Default)]
struct Names {
    path: Vec<String>,
    names: HashMap<TensorId, String>,
    failed: Option<String>,
}

impl Names {
    fn record<E: std::fmt::Debug>(&mut self, primitive: Result<TensorId, E>) {
        match primitive {
            Ok(id) => {
                let name = self.path.join(".");
                self.names.entry(id).or_insert(name);
            }
            Err(e) => {
                let at = self.path.join(".");
                self.failed
                    .get_or_insert(format!("parameter {at}: not on the capture device: {e:?}"));
            }
        }
    }
}

/// The capture-graph id of a tensor of any kind.
macro_rules! capture_id {
    ($tensor:expr) => {
        $tensor
            .try_into_primitive::<CaptureBackend>()
            .map(|t| t.id())
    };
}

impl ModuleVisitor for Names {
    fn enter_module(&mut self, name: &str, _container: &str) {
        self.path.push(name.into());
    }

    fn exit_module(&mut self, _name: &str, _container: &str) {
        self.path.pop();
    }

    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        self.record(capture_id!(param.val()));
    }

    fn visit_int<const D: usize>(&mut self, param: &Param<Tensor<D, Int>>) {
        self.record(capture_id!(param.val()));
    }

    fn visit_bool<const D: usize>(&mut self, param: &Param<Tensor<D, Bool>>) {
        self.record(capture_id!(param.val()));
    }
}

fn id<const D: usize>(tensor: &Tensor<D>) -> Result<TensorId, ExportError> {
    capture_id!(tensor.clone())
        .map_err(|e| ExportError::Capture(format!("not on the capture device: {e:?}")))
}

/// Runs `forward(module, inputs)` once on a fresh capture device and returns what it recorded.
/// Nothing is computed: shapes are known from the inputs, values only for parameters.
pub fn capture<M: Module, const D: usize>(
    module: &M,
    inputs: Vec<Tensor<D>>,
    forward: impl FnOnce(&M, Vec<Tensor<D>>) -> Vec<Tensor<D>>,
) -> Result<Captured, ExportError> {
    let device = Device::capture();
    let mut outcome: Option<Result<HashMap<TensorId, String>, ExportError>> = None;
    let graph = device.capture_scope(|scope| {
        // `valid()` gives the running statistics fresh storage: a plain clone shares it with the
        // caller's module, whose batch-norm state would move to the capture device with it.
        let module = module.valid().to_device(&device);
        let mut names = Names::default();
        module.visit(&mut names);
        if let Some(e) = names.failed {
            outcome = Some(Err(ExportError::Capture(e)));
            return scope.complete([], []);
        }
        let inputs: Vec<Tensor<D>> = inputs.into_iter().map(|t| t.to_device(&device)).collect();
        let input_ids: Result<Vec<_>, _> = inputs.iter().map(id).collect();
        let outputs = forward(&module, inputs);
        let output_ids: Result<Vec<_>, _> = outputs.iter().map(id).collect();
        match (input_ids, output_ids) {
            (Ok(i), Ok(o)) => {
                outcome = Some(Ok(names.names));
                scope.complete(i, o)
            }
            (Err(e), _) | (_, Err(e)) => {
                outcome = Some(Err(e));
                scope.complete([], [])
            }
        }
    });
    let names =
        outcome.unwrap_or_else(|| Err(ExportError::Capture("capture did not run".into())))?;
    let mut graph = graph.map_err(|e| ExportError::Capture(e.to_string()))?;
    // Initialisations of parameters stay as values; only those of boundaries are operations.
    let boundary: Vec<TensorId> = graph
        .graph
        .inputs
        .iter()
        .chain(&graph.graph.outputs)
        .copied()
        .collect();
    graph.graph.operations.retain(|op| match op {
        OperationIr::Init(init) => boundary.contains(&init.out.id),
        OperationIr::Drop(_) => false,
        _ => true,
    });
    Ok(Captured { graph, names })
}

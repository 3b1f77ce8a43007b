//! `export`: a module's forward pass captured (once, or at two batch sizes for a dynamic batch)
//! and lowered to one ONNX model with embedded weights, named inputs and outputs and metadata.

use crate::capture::{capture, Captured};
use crate::error::ExportError;
use crate::lowering::{lower, op_name};
use crate::proto::GraphBuilder;
use burn::module::Module;
use burn::tensor::{Device, Tensor};

/// ONNX operator set written (LayerNormalization needs 17; TensorRT 8.6 parses up to 17).
pub const OPSET: i64 = 17;

/// What to export: input names and shapes `[B, C, H, W]`, output names, dynamic batch, metadata.
#[derive(Debug, Clone)]
pub struct ExportSpec {
    /// Graph inputs in the forward's order.
    pub inputs: Vec<(String, [usize; 4])>,
    /// Graph outputs in the forward's order.
    pub outputs: Vec<String>,
    /// Leave the batch axis symbolic (`batch`) instead of the inputs' batch size.
    pub dynamic_batch: bool,
    /// `metadata_props` entries.
    pub metadata: Vec<(String, String)>,
}

/// An exported model.
#[derive(Debug, Clone)]
pub struct OnnxModel {
    /// The serialised ModelProto.
    pub bytes: Vec<u8>,
    /// Operator types used, in first-use order.
    pub op_types: Vec<String>,
    /// Output shapes at the inputs' batch size.
    pub output_shapes: Vec<Vec<usize>>,
}

fn record<M: Module>(
    module: &M,
    spec: &ExportSpec,
    batch: Option<usize>,
    forward: &dyn Fn(&M, Vec<Tensor<4>>) -> Vec<Tensor<4>>,
) -> Result<Captured, ExportError> {
    let device = Device::default();
    let inputs = spec
        .inputs
        .iter()
        .map(|(_, shape)| {
            let mut shape = *shape;
            if let Some(b) = batch {
                shape[0] = b;
            }
            Tensor::<4>::zeros(shape, &device)
        })
        .collect();
    capture(module, inputs, |m, x| forward(m, x))
}

/// Exports `forward(module, inputs)` as described by `spec`.
pub fn export<M: Module>(
    module: &M,
    spec: &ExportSpec,
    forward: &dyn Fn(&M, Vec<Tensor<4>>) -> Vec<Tensor<4>>,
) -> Result<OnnxModel, ExportError> {
    // A dynamic batch is traced at batch sizes 2 and 3: at 1, burn skips some reshapes and
    // broadcasts that are no-ops there, so the two traces would not line up.
    let (main, twin) = if spec.dynamic_batch {
        let batch = spec.inputs.first().map_or(2, |(_, s)| s[0].max(2));
        (
            record(module, spec, Some(batch), forward)?,
            Some(record(module, spec, Some(batch + 1), forward)?),
        )
    } else {
        (record(module, spec, None, forward)?, None)
    };
    let graph = &main.graph.graph;
    if let Some(twin) = &twin {
        let ops = &twin.graph.graph.operations;
        if ops.len() != graph.operations.len() {
            return Err(ExportError::Capture(format!(
                "the forward records {} operations at one batch size and {} at another: it depends on the batch, which a dynamic batch cannot express",
                graph.operations.len(),
                ops.len()
            )));
        }
        if let Some(i) = (0..ops.len()).find(|&i| op_name(&ops[i]) != op_name(&graph.operations[i]))
        {
            return Err(ExportError::Capture(format!(
                "operation {i} is {} at one batch size and {} at another",
                op_name(&graph.operations[i]),
                op_name(&ops[i])
            )));
        }
    }
    if graph.inputs.len() != spec.inputs.len() || graph.outputs.len() != spec.outputs.len() {
        return Err(ExportError::Capture(format!(
            "{} inputs and {} outputs recorded, {} and {} named",
            graph.inputs.len(),
            graph.outputs.len(),
            spec.inputs.len(),
            spec.outputs.len()
        )));
    }
    let mut g = GraphBuilder::new(main.names.clone());
    let batch = [(0usize, "batch")];
    let symbolic: &[(usize, &str)] = if spec.dynamic_batch { &batch } else { &[] };
    for (id, (name, shape)) in graph.inputs.iter().zip(&spec.inputs) {
        g.rename(*id, name);
        g.boundary(false, name, shape, symbolic);
    }
    let shapes = output_shapes(&main);
    for ((id, name), shape) in graph.outputs.iter().zip(&spec.outputs).zip(&shapes) {
        if graph.inputs.contains(id) {
            return Err(ExportError::Capture(format!("output `{name}` is an input")));
        }
        g.rename(*id, name);
        g.boundary(true, name, shape, symbolic);
    }
    for (id, data) in &main.graph.values {
        if !graph.inputs.contains(id) {
            g.initializer(*id, data)?;
        }
    }
    let twin_ops = twin.as_ref().map(|t| &t.graph.graph.operations);
    for (index, op) in graph.operations.iter().enumerate() {
        lower(&mut g, index, op, twin_ops.map(|ops| &ops[index]))?;
    }
    let op_types = g.op_types();
    let bytes = g.finish(OPSET, &spec.metadata)?;
    Ok(OnnxModel {
        bytes,
        op_types,
        output_shapes: shapes,
    })
}

/// The shapes of the graph outputs, from the operations that produce them.
fn output_shapes(captured: &Captured) -> Vec<Vec<usize>> {
    let graph = &captured.graph.graph;
    graph
        .outputs
        .iter()
        .map(|id| {
            graph
                .operations
                .iter()
                .flat_map(|op| op.outputs())
                .find(|t| t.id == *id)
                .map(|t| t.shape.to_vec())
                .unwrap_or_default()
        })
        .collect()
}

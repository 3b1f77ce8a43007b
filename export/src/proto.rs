//! Writing an ONNX model (the protobuf messages of onnx-ir): tensor names, initialisers and
//! constants, nodes with attributes, graph inputs and outputs with symbolic axes, metadata.

use crate::ExportError;
use burn::backend::ir::TensorId;
use burn::tensor::{DType, TensorData};
use onnx_ir::{AttributeProto, AttributeType, GraphProto, Message, ModelProto, NodeProto};
use onnx_ir::{TensorProto, ValueInfoProto};
use std::collections::HashMap;

/// ONNX element type codes (`TensorProto.DataType`).
pub mod elem {
    /// float32.
    pub const FLOAT: i32 = 1;
    /// int32.
    pub const INT32: i32 = 6;
    /// int64.
    pub const INT64: i32 = 7;
    /// bool.
    pub const BOOL: i32 = 9;
}

/// The ONNX element type of a burn dtype, if ONNX export supports it.
pub fn elem_type(dtype: DType) -> Option<i32> {
    match dtype {
        DType::F32 => Some(elem::FLOAT),
        DType::I64 => Some(elem::INT64),
        DType::I32 => Some(elem::INT32),
        DType::Bool(_) => Some(elem::BOOL),
        _ => None,
    }
}

/// A node attribute value.
pub enum Attr {
    /// One integer.
    Int(i64),
    /// One float.
    Float(f32),
    /// Integers.
    Ints(Vec<i64>),
    /// A string.
    Str(&'static str),
}

/// A graph under construction: names of burn tensors, nodes, initialisers, constants.
pub struct GraphBuilder {
    graph: GraphProto,
    names: HashMap<TensorId, String>,
    counter: usize,
}

impl GraphBuilder {
    /// An empty graph whose burn tensors are named from `names` (parameters) or by id.
    pub fn new(names: HashMap<TensorId, String>) -> Self {
        let mut graph = GraphProto::new();
        graph.name = "cotnav".into();
        GraphBuilder {
            graph,
            names,
            counter: 0,
        }
    }

    /// The ONNX name of a burn tensor.
    pub fn name(&mut self, id: TensorId) -> String {
        self.names
            .entry(id)
            .or_insert_with(|| format!("t{}", id.value()))
            .clone()
    }

    /// Renames a burn tensor (the graph's inputs and outputs get their public names).
    pub fn rename(&mut self, id: TensorId, name: &str) {
        self.names.insert(id, name.into());
    }

    /// A fresh name for an intermediate value.
    pub fn fresh(&mut self, hint: &str) -> String {
        self.counter += 1;
        format!("{hint}_{}", self.counter)
    }

    /// Embeds a captured value as an initialiser under its tensor's name.
    pub fn initializer(&mut self, id: TensorId, data: &TensorData) -> Result<(), ExportError> {
        let name = self.name(id);
        let unsupported = |reason: String| ExportError::Unsupported {
            index: 0,
            op: format!("value {name}"),
            reason,
        };
        let data_type = elem_type(data.dtype())
            .ok_or_else(|| unsupported(format!("initialiser of dtype {:?}", data.dtype())))?;
        let mut tensor = TensorProto::new();
        tensor.name = name.clone();
        tensor.data_type = data_type;
        tensor.dims = data.shape().iter().map(|&d| d as i64).collect();
        tensor.raw_data = match data.dtype() {
            DType::Bool(_) => {
                let values: Vec<bool> = data
                    .try_to_vec()
                    .map_err(|e| unsupported(format!("{e:?}")))?;
                values.into_iter().map(u8::from).collect::<Vec<u8>>().into()
            }
            _ => data.as_bytes().to_vec().into(),
        };
        self.graph.initializer.push(tensor);
        Ok(())
    }

    fn constant(&mut self, hint: &str, data_type: i32, dims: Vec<i64>, bytes: Vec<u8>) -> String {
        let name = self.fresh(hint);
        let mut tensor = TensorProto::new();
        tensor.name = name.clone();
        tensor.data_type = data_type;
        tensor.dims = dims;
        tensor.raw_data = bytes.into();
        self.graph.initializer.push(tensor);
        name
    }

    /// A constant int64 vector (shapes, axes, slice bounds).
    pub fn ints(&mut self, hint: &str, values: &[i64]) -> String {
        let bytes = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        self.constant(hint, elem::INT64, vec![values.len() as i64], bytes)
    }

    /// A constant float32 tensor of shape `dims` (row-major `values`).
    pub fn floats(&mut self, hint: &str, dims: &[usize], values: &[f32]) -> String {
        let bytes = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let dims = dims.iter().map(|&d| d as i64).collect();
        self.constant(hint, elem::FLOAT, dims, bytes)
    }

    /// A constant scalar (rank 0) of element type `data_type` (float32 or int64).
    pub fn scalar(&mut self, hint: &str, data_type: i32, value: f64) -> String {
        let bytes = match data_type {
            elem::INT64 => (value as i64).to_le_bytes().to_vec(),
            elem::INT32 => (value as i32).to_le_bytes().to_vec(),
            elem::BOOL => vec![u8::from(value != 0.0)],
            _ => (value as f32).to_le_bytes().to_vec(),
        };
        self.constant(hint, data_type, vec![], bytes)
    }

    /// Appends a node.
    pub fn node(
        &mut self,
        op_type: &str,
        inputs: Vec<String>,
        outputs: Vec<String>,
        attributes: Vec<(&str, Attr)>,
    ) {
        let mut node = NodeProto::new();
        node.name = format!("{op_type}_{}", self.graph.node.len());
        node.op_type = op_type.into();
        node.input = inputs;
        node.output = outputs;
        for (name, value) in attributes {
            let mut attribute = AttributeProto::new();
            attribute.name = name.into();
            match value {
                Attr::Int(i) => {
                    attribute.type_ = AttributeType::INT.into();
                    attribute.i = i;
                }
                Attr::Float(f) => {
                    attribute.type_ = AttributeType::FLOAT.into();
                    attribute.f = f;
                }
                Attr::Ints(ints) => {
                    attribute.type_ = AttributeType::INTS.into();
                    attribute.ints = ints;
                }
                Attr::Str(s) => {
                    attribute.type_ = AttributeType::STRING.into();
                    attribute.s = s.as_bytes().to_vec().into();
                }
            }
            node.attribute.push(attribute);
        }
        self.graph.node.push(node);
    }

    /// Declares a graph input or output: float32 of `shape`, axes in `symbolic` named.
    pub fn boundary(
        &mut self,
        output: bool,
        name: &str,
        shape: &[usize],
        symbolic: &[(usize, &str)],
    ) {
        let mut info = ValueInfoProto::new();
        info.name = name.into();
        let tensor = info.type_.mut_or_insert_default().mut_tensor_type();
        tensor.elem_type = elem::FLOAT;
        let dims = &mut tensor.shape.mut_or_insert_default().dim;
        for (axis, &size) in shape.iter().enumerate() {
            dims.push(Default::default());
            let dim = dims.last_mut().expect("just pushed");
            match symbolic.iter().find(|(a, _)| *a == axis) {
                Some((_, param)) => dim.set_dim_param((*param).into()),
                None => dim.set_dim_value(size as i64),
            }
        }
        if output {
            self.graph.output.push(info);
        } else {
            self.graph.input.push(info);
        }
    }

    /// The op types used so far, in first-use order.
    pub fn op_types(&self) -> Vec<String> {
        let mut seen = Vec::new();
        for node in &self.graph.node {
            if !seen.contains(&node.op_type) {
                seen.push(node.op_type.clone());
            }
        }
        seen
    }

    /// The finished model: opset `opset`, producer cotnav, `metadata` as `metadata_props`.
    pub fn finish(self, opset: i64, metadata: &[(String, String)]) -> Result<Vec<u8>, ExportError> {
        let mut model = ModelProto::new();
        model.ir_version = 8;
        model.producer_name = "cotnav".into();
        model.producer_version = env!("CARGO_PKG_VERSION").into();
        model.opset_import.push(Default::default());
        let import = model.opset_import.last_mut().expect("just pushed");
        import.domain = String::new();
        import.version = opset;
        for (key, value) in metadata {
            model.metadata_props.push(Default::default());
            let entry = model.metadata_props.last_mut().expect("just pushed");
            entry.key = key.clone();
            entry.value = value.clone();
        }
        *model.graph.mut_or_insert_default() = self.graph;
        model
            .write_to_bytes()
            .map_err(|e| ExportError::Serialization(e.to_string()))
    }
}

/// Whether `bytes` are an ONNX model that cotnav wrote (its `producer_name`), so `--force` may
/// replace the file.
pub fn written_by_cotnav(bytes: &[u8]) -> bool {
    ModelProto::parse_from_bytes(bytes).is_ok_and(|m| m.producer_name == "cotnav")
}

//! The lowering table: each operation of burn's captured graph as standard ONNX (opset 17)
//! operators that TensorRT parses. One `match` holds every supported operation; anything else is
//! refused with its name and position.
//!
//! With a dynamic batch, each operation comes with its twin from a second capture at another
//! batch size: axes whose sizes differ between the two follow the batch, and the shape
//! constants of Reshape, Slice and Expand are written so ONNX Runtime and TensorRT recompute them.

use crate::error::ExportError;
use crate::proto::{elem, elem_type, Attr, GraphBuilder};
use burn::backend::ir::{
    ActivationOperationIr, BaseOperationIr, FloatOperationIr, InterpolateModeIr, ModuleOperationIr,
    NumericOperationIr, OperationIr, ScalarIr, TensorIr,
};

/// Lowers one operation (its position `index`; `twin` the same operation at another batch size
/// when exporting a dynamic batch) into nodes of `g`.
pub fn lower(
    g: &mut GraphBuilder,
    index: usize,
    op: &OperationIr,
    twin: Option<&OperationIr>,
) -> Result<(), ExportError> {
    let mut at = Lowering { g, index, op };
    match op {
        OperationIr::Init(_) | OperationIr::Drop(_) => Ok(()),
        OperationIr::NumericFloat(_, numeric) => at.numeric(numeric),
        OperationIr::Float(_, float) => at.float(float),
        OperationIr::BaseFloat(base) | OperationIr::BaseBool(base) => {
            let twin = match twin {
                Some(OperationIr::BaseFloat(t)) | Some(OperationIr::BaseBool(t)) => Some(t),
                _ => None,
            };
            at.base(base, twin)
        }
        OperationIr::Activation(activation) => at.activation(activation),
        OperationIr::Module(module) => at.module(module),
        _ => Err(at.unsupported("no ONNX lowering for this operation")),
    }
}

/// burn's name of an operation (`Module(Conv2d`, `Float(F32, Cross`), for error messages.
pub fn op_name(op: &OperationIr) -> String {
    let text = format!("{op:?}");
    let mut end = 0;
    for (count, (i, _)) in text.match_indices('(').enumerate() {
        end = i;
        if count == 1 {
            break;
        }
    }
    let name = &text[..end.max(text.find('(').unwrap_or(text.len()))];
    name.replace('(', " ").replace("F32, ", "")
}

/// Axes whose sizes differ between two captures at different batch sizes.
fn batch_axes(a: &[usize], b: &[usize]) -> Vec<usize> {
    (0..a.len()).filter(|&i| a.get(i) != b.get(i)).collect()
}

fn as_f64(s: &ScalarIr) -> f64 {
    match *s {
        ScalarIr::Float(v) => v,
        ScalarIr::Int(v) => v as f64,
        ScalarIr::UInt(v) => v as f64,
        ScalarIr::Bool(v) => f64::from(u8::from(v)),
    }
}

/// The `[out, size]` matrix whose row `i` averages adaptive pooling's window `i`: from
/// `floor(i · size / out)` to `ceil((i + 1) · size / out)`.
fn pooling_matrix(size: usize, out: usize) -> Vec<f32> {
    let mut m = vec![0.0; out * size];
    for i in 0..out {
        let (start, end) = (i * size / out, ((i + 1) * size).div_ceil(out));
        for j in start..end {
            m[i * size + j] = 1.0 / (end - start) as f32;
        }
    }
    m
}

/// A row-major `[rows, cols]` matrix transposed.
fn transpose(m: &[f32], rows: usize, cols: usize) -> Vec<f32> {
    (0..cols * rows)
        .map(|k| m[(k % rows) * cols + k / rows])
        .collect()
}

fn ints(values: &[usize]) -> Vec<i64> {
    values.iter().map(|&v| v as i64).collect()
}

struct Lowering<'a> {
    g: &'a mut GraphBuilder,
    index: usize,
    op: &'a OperationIr,
}

impl Lowering<'_> {
    fn unsupported(&self, reason: &str) -> ExportError {
        let shapes: Vec<String> = self
            .op
            .outputs()
            .map(|t| format!("{:?}", t.shape.to_vec()))
            .collect();
        ExportError::Unsupported {
            index: self.index,
            op: format!("{}, output {}", op_name(self.op), shapes.join(" ")),
            reason: reason.into(),
        }
    }

    fn name(&mut self, t: &TensorIr) -> String {
        self.g.name(t.id)
    }

    /// One node from tensors to the output tensor.
    fn emit(
        &mut self,
        op_type: &str,
        inputs: &[&TensorIr],
        out: &TensorIr,
        attrs: Vec<(&str, Attr)>,
    ) {
        let inputs = inputs.iter().map(|t| self.name(t)).collect();
        let out = self.name(out);
        self.g.node(op_type, inputs, vec![out], attrs);
    }

    /// `op_type(input, scalar)` with the scalar as a constant of the input's element type.
    fn with_scalar(
        &mut self,
        op_type: &str,
        lhs: &TensorIr,
        rhs: f64,
        out: &TensorIr,
    ) -> Result<(), ExportError> {
        let data_type = elem_type(lhs.dtype).ok_or_else(|| self.unsupported("dtype"))?;
        let scalar = self.g.scalar("scalar", data_type, rhs);
        let lhs = self.name(lhs);
        let out = self.name(out);
        self.g.node(op_type, vec![lhs, scalar], vec![out], vec![]);
        Ok(())
    }

    fn numeric(&mut self, op: &NumericOperationIr) -> Result<(), ExportError> {
        use NumericOperationIr as N;
        match op {
            N::Add(b) => self.emit("Add", &[&b.lhs, &b.rhs], &b.out, vec![]),
            N::Sub(b) => self.emit("Sub", &[&b.lhs, &b.rhs], &b.out, vec![]),
            N::Mul(b) => self.emit("Mul", &[&b.lhs, &b.rhs], &b.out, vec![]),
            N::Div(b) => self.emit("Div", &[&b.lhs, &b.rhs], &b.out, vec![]),
            N::Greater(b) => self.emit("Greater", &[&b.lhs, &b.rhs], &b.out, vec![]),
            N::GreaterEqual(b) => self.emit("GreaterOrEqual", &[&b.lhs, &b.rhs], &b.out, vec![]),
            N::Lower(b) => self.emit("Less", &[&b.lhs, &b.rhs], &b.out, vec![]),
            N::LowerEqual(b) => self.emit("LessOrEqual", &[&b.lhs, &b.rhs], &b.out, vec![]),
            N::AddScalar(s) => return self.with_scalar("Add", &s.lhs, as_f64(&s.rhs), &s.out),
            N::SubScalar(s) => return self.with_scalar("Sub", &s.lhs, as_f64(&s.rhs), &s.out),
            N::MulScalar(s) => return self.with_scalar("Mul", &s.lhs, as_f64(&s.rhs), &s.out),
            N::DivScalar(s) => return self.with_scalar("Div", &s.lhs, as_f64(&s.rhs), &s.out),
            N::PowiScalar(s) => return self.with_scalar("Pow", &s.lhs, as_f64(&s.rhs), &s.out),
            N::GreaterElem(s) => {
                return self.with_scalar("Greater", &s.lhs, as_f64(&s.rhs), &s.out)
            }
            N::GreaterEqualElem(s) => {
                return self.with_scalar("GreaterOrEqual", &s.lhs, as_f64(&s.rhs), &s.out)
            }
            N::LowerElem(s) => return self.with_scalar("Less", &s.lhs, as_f64(&s.rhs), &s.out),
            N::LowerEqualElem(s) => {
                return self.with_scalar("LessOrEqual", &s.lhs, as_f64(&s.rhs), &s.out)
            }
            N::Abs(u) => self.emit("Abs", &[&u.input], &u.out, vec![]),
            N::Neg(u) => self.emit("Neg", &[&u.input], &u.out, vec![]),
            N::Sign(u) => self.emit("Sign", &[&u.input], &u.out, vec![]),
            N::MeanDim(r) => self.emit(
                "ReduceMean",
                &[&r.input],
                &r.out,
                vec![
                    ("axes", Attr::Ints(vec![r.axis as i64])),
                    ("keepdims", Attr::Int(1)),
                ],
            ),
            N::MaxDim(r) => self.emit(
                "ReduceMax",
                &[&r.input],
                &r.out,
                vec![
                    ("axes", Attr::Ints(vec![r.axis as i64])),
                    ("keepdims", Attr::Int(1)),
                ],
            ),
            N::MinDim(r) => self.emit(
                "ReduceMin",
                &[&r.input],
                &r.out,
                vec![
                    ("axes", Attr::Ints(vec![r.axis as i64])),
                    ("keepdims", Attr::Int(1)),
                ],
            ),
            N::SumDim(r) => {
                // ReduceSum takes its axes as an input from opset 13.
                let axes = self.g.ints("axes", &[r.axis as i64]);
                let input = self.name(&r.input);
                let out = self.name(&r.out);
                self.g.node(
                    "ReduceSum",
                    vec![input, axes],
                    vec![out],
                    vec![("keepdims", Attr::Int(1))],
                );
            }
            N::Clamp(c) => {
                return self.clip(
                    &c.tensor,
                    Some(as_f64(&c.min)),
                    Some(as_f64(&c.max)),
                    &c.out,
                )
            }
            N::ClampMin(s) => return self.clip(&s.lhs, Some(as_f64(&s.rhs)), None, &s.out),
            N::ClampMax(s) => return self.clip(&s.lhs, None, Some(as_f64(&s.rhs)), &s.out),
            _ => return Err(self.unsupported("no ONNX lowering for this operation")),
        }
        Ok(())
    }

    fn clip(
        &mut self,
        x: &TensorIr,
        min: Option<f64>,
        max: Option<f64>,
        out: &TensorIr,
    ) -> Result<(), ExportError> {
        let data_type = elem_type(x.dtype).ok_or_else(|| self.unsupported("dtype"))?;
        let min = min.map_or(String::new(), |v| self.g.scalar("min", data_type, v));
        let max = max.map_or(String::new(), |v| self.g.scalar("max", data_type, v));
        let x = self.name(x);
        let out = self.name(out);
        self.g.node("Clip", vec![x, min, max], vec![out], vec![]);
        Ok(())
    }

    fn float(&mut self, op: &FloatOperationIr) -> Result<(), ExportError> {
        use FloatOperationIr as F;
        match op {
            F::Exp(u) => self.emit("Exp", &[&u.input], &u.out, vec![]),
            F::Log(u) => self.emit("Log", &[&u.input], &u.out, vec![]),
            F::Sqrt(u) => self.emit("Sqrt", &[&u.input], &u.out, vec![]),
            F::Erf(u) => self.emit("Erf", &[&u.input], &u.out, vec![]),
            F::Tanh(u) => self.emit("Tanh", &[&u.input], &u.out, vec![]),
            F::Sin(u) => self.emit("Sin", &[&u.input], &u.out, vec![]),
            F::Cos(u) => self.emit("Cos", &[&u.input], &u.out, vec![]),
            F::Floor(u) => self.emit("Floor", &[&u.input], &u.out, vec![]),
            F::Ceil(u) => self.emit("Ceil", &[&u.input], &u.out, vec![]),
            F::Round(u) => self.emit("Round", &[&u.input], &u.out, vec![]),
            F::Matmul(m) => self.emit("MatMul", &[&m.lhs, &m.rhs], &m.out, vec![]),
            F::Powf(b) => self.emit("Pow", &[&b.lhs, &b.rhs], &b.out, vec![]),
            F::PowfScalar(s) => return self.with_scalar("Pow", &s.lhs, as_f64(&s.rhs), &s.out),
            F::Recip(u) => {
                // TensorRT has no Reciprocal: 1 / x.
                let one = self.g.scalar("one", elem::FLOAT, 1.0);
                let x = self.name(&u.input);
                let out = self.name(&u.out);
                self.g.node("Div", vec![one, x], vec![out], vec![]);
            }
            F::Log1p(u) => {
                let one = self.g.scalar("one", elem::FLOAT, 1.0);
                let x = self.name(&u.input);
                let shifted = self.g.fresh("log1p");
                self.g
                    .node("Add", vec![x, one], vec![shifted.clone()], vec![]);
                let out = self.name(&u.out);
                self.g.node("Log", vec![shifted], vec![out], vec![]);
            }
            F::IntoInt(c) => {
                let to = elem_type(c.out.dtype).ok_or_else(|| self.unsupported("dtype"))?;
                self.emit(
                    "Cast",
                    &[&c.input],
                    &c.out,
                    vec![("to", Attr::Int(to as i64))],
                );
            }
            _ => return Err(self.unsupported("no ONNX lowering for this operation")),
        }
        Ok(())
    }

    fn base(
        &mut self,
        op: &BaseOperationIr,
        twin: Option<&BaseOperationIr>,
    ) -> Result<(), ExportError> {
        use BaseOperationIr as B;
        match (op, twin) {
            (B::Reshape(r), twin) => {
                let mut shape = ints(&r.out.shape);
                if let Some(B::Reshape(t)) = twin {
                    let moving = batch_axes(&r.out.shape, &t.out.shape);
                    let input_moving = batch_axes(&r.input.shape, &t.input.shape);
                    match moving.as_slice() {
                        [] => {}
                        [0] if input_moving == [0] && r.out.shape[0] == r.input.shape[0] => {
                            shape[0] = 0
                        }
                        [axis] => shape[*axis] = -1,
                        _ => {
                            return Err(
                                self.unsupported("more than one reshaped axis follows the batch")
                            )
                        }
                    }
                }
                let shape = self.g.ints("shape", &shape);
                let input = self.name(&r.input);
                let out = self.name(&r.out);
                self.g
                    .node("Reshape", vec![input, shape], vec![out], vec![]);
            }
            (B::Expand(r), twin) => {
                let mut shape = ints(&r.out.shape);
                if let Some(B::Expand(t)) = twin {
                    for axis in batch_axes(&r.out.shape, &t.out.shape) {
                        let rank_gap = r.out.shape.len() - r.input.shape.len();
                        let kept =
                            axis >= rank_gap && r.input.shape[axis - rank_gap] == r.out.shape[axis];
                        if !kept {
                            return Err(self.unsupported("expands the batch axis"));
                        }
                        // Expand broadcasts both ways: 1 keeps the input's (batch) size.
                        shape[axis] = 1;
                    }
                }
                let shape = self.g.ints("shape", &shape);
                let input = self.name(&r.input);
                let out = self.name(&r.out);
                self.g.node("Expand", vec![input, shape], vec![out], vec![]);
            }
            (B::SwapDims(s), _) => {
                let mut perm: Vec<i64> = (0..s.input.shape.len() as i64).collect();
                perm.swap(s.dim1, s.dim2);
                self.emit(
                    "Transpose",
                    &[&s.input],
                    &s.out,
                    vec![("perm", Attr::Ints(perm))],
                );
            }
            (B::Permute(p), _) => self.emit(
                "Transpose",
                &[&p.input],
                &p.out,
                vec![("perm", Attr::Ints(ints(&p.axes)))],
            ),
            (B::Cat(c), _) => {
                let inputs: Vec<&TensorIr> = c.tensors.iter().collect();
                self.emit(
                    "Concat",
                    &inputs,
                    &c.out,
                    vec![("axis", Attr::Int(c.dim as i64))],
                );
            }
            (B::Slice(s), twin) => {
                let moving = match twin {
                    Some(B::Slice(t)) => batch_axes(&s.tensor.shape, &t.tensor.shape),
                    _ => vec![],
                };
                let (mut starts, mut ends, mut axes, mut steps) = (vec![], vec![], vec![], vec![]);
                for (axis, range) in s.ranges.iter().enumerate() {
                    let size = s.tensor.shape[axis] as isize;
                    let end = range.end.unwrap_or(size);
                    if range.step < 1 {
                        return Err(self.unsupported("slices with a negative step"));
                    }
                    if range.start == 0 && end == size && range.step == 1 {
                        continue;
                    }
                    if moving.contains(&axis) {
                        return Err(self.unsupported("slices the batch axis"));
                    }
                    starts.push(range.start as i64);
                    ends.push(end as i64);
                    axes.push(axis as i64);
                    steps.push(range.step as i64);
                }
                let input = self.name(&s.tensor);
                let out = self.name(&s.out);
                if axes.is_empty() {
                    self.g.node("Identity", vec![input], vec![out], vec![]);
                } else {
                    let starts = self.g.ints("starts", &starts);
                    let ends = self.g.ints("ends", &ends);
                    let axes = self.g.ints("axes", &axes);
                    let steps = self.g.ints("steps", &steps);
                    self.g.node(
                        "Slice",
                        vec![input, starts, ends, axes, steps],
                        vec![out],
                        vec![],
                    );
                }
            }
            (B::MaskWhere(m), _) => {
                self.emit("Where", &[&m.mask, &m.value, &m.tensor], &m.out, vec![])
            }
            (B::MaskFill(m), _) => {
                let data_type =
                    elem_type(m.tensor.dtype).ok_or_else(|| self.unsupported("dtype"))?;
                let value = self.g.scalar("fill", data_type, as_f64(&m.value));
                let mask = self.name(&m.mask);
                let tensor = self.name(&m.tensor);
                let out = self.name(&m.out);
                self.g
                    .node("Where", vec![mask, value, tensor], vec![out], vec![]);
            }
            (B::Equal(b), _) => self.emit("Equal", &[&b.lhs, &b.rhs], &b.out, vec![]),
            (B::EqualElem(s), _) => {
                return self.with_scalar("Equal", &s.lhs, as_f64(&s.rhs), &s.out)
            }
            (B::Cast(c), _) => {
                let to = elem_type(c.out.dtype).ok_or_else(|| self.unsupported("dtype"))?;
                self.emit(
                    "Cast",
                    &[&c.input],
                    &c.out,
                    vec![("to", Attr::Int(to as i64))],
                );
            }
            _ => return Err(self.unsupported("no ONNX lowering for this operation")),
        }
        Ok(())
    }

    fn activation(&mut self, op: &ActivationOperationIr) -> Result<(), ExportError> {
        use ActivationOperationIr as A;
        match op {
            A::Relu(u) => self.emit("Relu", &[&u.input], &u.out, vec![]),
            A::Sigmoid(u) => self.emit("Sigmoid", &[&u.input], &u.out, vec![]),
            A::Softmax(d) => self.emit(
                "Softmax",
                &[&d.input],
                &d.out,
                vec![("axis", Attr::Int(d.axis as i64))],
            ),
            A::LogSoftmax(d) => self.emit(
                "LogSoftmax",
                &[&d.input],
                &d.out,
                vec![("axis", Attr::Int(d.axis as i64))],
            ),
            A::LeakyRelu(s) => self.emit(
                "LeakyRelu",
                &[&s.lhs],
                &s.out,
                vec![("alpha", Attr::Float(as_f64(&s.rhs) as f32))],
            ),
            A::Gelu(u) => {
                // Exact GELU (burn's): x · (1 + erf(x / √2)) / 2; Gelu itself is opset 20.
                let x = self.name(&u.input);
                let root2 = self
                    .g
                    .scalar("sqrt2", elem::FLOAT, std::f64::consts::SQRT_2);
                let one = self.g.scalar("one", elem::FLOAT, 1.0);
                let half = self.g.scalar("half", elem::FLOAT, 0.5);
                let scaled = self.g.fresh("gelu");
                self.g
                    .node("Div", vec![x.clone(), root2], vec![scaled.clone()], vec![]);
                let erf = self.g.fresh("gelu");
                self.g.node("Erf", vec![scaled], vec![erf.clone()], vec![]);
                let shifted = self.g.fresh("gelu");
                self.g
                    .node("Add", vec![erf, one], vec![shifted.clone()], vec![]);
                let product = self.g.fresh("gelu");
                self.g
                    .node("Mul", vec![x, shifted], vec![product.clone()], vec![]);
                let out = self.name(&u.out);
                self.g.node("Mul", vec![product, half], vec![out], vec![]);
            }
            _ => return Err(self.unsupported("no ONNX lowering for this operation")),
        }
        Ok(())
    }

    fn module(&mut self, op: &ModuleOperationIr) -> Result<(), ExportError> {
        use ModuleOperationIr as M;
        match op {
            M::Conv2d(c) => {
                let o = &c.options;
                let mut inputs = vec![&c.x, &c.weight];
                inputs.extend(c.bias.as_ref());
                let kernel = ints(&c.weight.shape[2..]);
                let pads = vec![
                    o.padding[0].0 as i64,
                    o.padding[1].0 as i64,
                    o.padding[0].1 as i64,
                    o.padding[1].1 as i64,
                ];
                self.emit(
                    "Conv",
                    &inputs,
                    &c.out,
                    vec![
                        ("kernel_shape", Attr::Ints(kernel)),
                        ("strides", Attr::Ints(ints(&o.stride))),
                        ("pads", Attr::Ints(pads)),
                        ("dilations", Attr::Ints(ints(&o.dilation))),
                        ("group", Attr::Int(o.groups as i64)),
                    ],
                );
            }
            M::ConvTranspose2d(c) => {
                let o = &c.options;
                let mut inputs = vec![&c.x, &c.weight];
                inputs.extend(c.bias.as_ref());
                let kernel = ints(&c.weight.shape[2..]);
                let p = ints(&o.padding);
                self.emit(
                    "ConvTranspose",
                    &inputs,
                    &c.out,
                    vec![
                        ("kernel_shape", Attr::Ints(kernel)),
                        ("strides", Attr::Ints(ints(&o.stride))),
                        ("pads", Attr::Ints(vec![p[0], p[1], p[0], p[1]])),
                        ("output_padding", Attr::Ints(ints(&o.padding_out))),
                        ("dilations", Attr::Ints(ints(&o.dilation))),
                        ("group", Attr::Int(o.groups as i64)),
                    ],
                );
            }
            M::MaxPool2d(p) => {
                let pad = ints(&p.padding);
                self.emit(
                    "MaxPool",
                    &[&p.x],
                    &p.out,
                    vec![
                        ("kernel_shape", Attr::Ints(ints(&p.kernel_size))),
                        ("strides", Attr::Ints(ints(&p.stride))),
                        ("pads", Attr::Ints(vec![pad[0], pad[1], pad[0], pad[1]])),
                        ("dilations", Attr::Ints(ints(&p.dilation))),
                        ("ceil_mode", Attr::Int(i64::from(p.ceil_mode))),
                    ],
                );
            }
            M::AvgPool2d(p) => {
                let pad = ints(&p.padding);
                self.emit(
                    "AveragePool",
                    &[&p.x],
                    &p.out,
                    vec![
                        ("kernel_shape", Attr::Ints(ints(&p.kernel_size))),
                        ("strides", Attr::Ints(ints(&p.stride))),
                        ("pads", Attr::Ints(vec![pad[0], pad[1], pad[0], pad[1]])),
                        (
                            "count_include_pad",
                            Attr::Int(i64::from(p.count_include_pad)),
                        ),
                        ("ceil_mode", Attr::Int(i64::from(p.ceil_mode))),
                    ],
                );
            }
            M::AdaptiveAvgPool2d(p) => {
                let (h, w) = (p.x.shape[2], p.x.shape[3]);
                let [oh, ow] = p.output_size;
                if [oh, ow] == [1, 1] {
                    self.emit("GlobalAveragePool", &[&p.x], &p.out, vec![]);
                } else if h % oh == 0 && w % ow == 0 {
                    let k = vec![(h / oh) as i64, (w / ow) as i64];
                    self.emit(
                        "AveragePool",
                        &[&p.x],
                        &p.out,
                        vec![
                            ("kernel_shape", Attr::Ints(k.clone())),
                            ("strides", Attr::Ints(k)),
                        ],
                    );
                } else {
                    // Uneven windows (PyTorch's and burn's floor/ceil bounds): the average is
                    // separable, `P_h · X · P_wᵀ` with each row of P averaging one window.
                    if elem_type(p.x.dtype) != Some(elem::FLOAT) {
                        return Err(self.unsupported("adaptive pooling of a non-float32 tensor"));
                    }
                    let rows = self.g.floats("pool_rows", &[oh, h], &pooling_matrix(h, oh));
                    let cols_t = transpose(&pooling_matrix(w, ow), ow, w);
                    let cols = self.g.floats("pool_cols", &[w, ow], &cols_t);
                    let x = self.name(&p.x);
                    let left = self.g.fresh("pooled_rows");
                    self.g
                        .node("MatMul", vec![rows, x], vec![left.clone()], vec![]);
                    let out = self.name(&p.out);
                    self.g.node("MatMul", vec![left, cols], vec![out], vec![]);
                }
            }
            M::Interpolate(i) => {
                let (mode, transform) = match (&i.options.mode, i.options.align_corners) {
                    // burn's nearest: source = floor(destination · in / out).
                    (InterpolateModeIr::Nearest, _) => ("nearest", "asymmetric"),
                    (InterpolateModeIr::Bilinear, true) => ("linear", "align_corners"),
                    (InterpolateModeIr::Bilinear, false) => ("linear", "half_pixel"),
                    _ => return Err(self.unsupported("only nearest and bilinear interpolation")),
                };
                // sizes = [batch, channels] of the input at run time, then the output H, W.
                let x = self.name(&i.x);
                let shape = self.g.fresh("resize_shape");
                self.g.node(
                    "Shape",
                    vec![x.clone()],
                    vec![shape.clone()],
                    vec![("start", Attr::Int(0)), ("end", Attr::Int(2))],
                );
                let hw = self.g.ints("resize_hw", &ints(&i.output_size));
                let sizes = self.g.fresh("resize_sizes");
                self.g.node(
                    "Concat",
                    vec![shape, hw],
                    vec![sizes.clone()],
                    vec![("axis", Attr::Int(0))],
                );
                let out = self.name(&i.out);
                let mut attrs = vec![
                    ("mode", Attr::Str(mode)),
                    ("coordinate_transformation_mode", Attr::Str(transform)),
                ];
                if mode == "nearest" {
                    attrs.push(("nearest_mode", Attr::Str("floor")));
                }
                self.g.node(
                    "Resize",
                    vec![x, String::new(), String::new(), sizes],
                    vec![out],
                    attrs,
                );
            }
            M::BatchNorm(b) => {
                let eps = as_f64(&b.epsilon) as f32;
                self.emit(
                    "BatchNormalization",
                    &[&b.x, &b.gamma, &b.beta, &b.mean, &b.variance],
                    &b.out,
                    vec![("epsilon", Attr::Float(eps))],
                );
            }
            M::LayerNorm(l) => {
                let eps = as_f64(&l.epsilon) as f32;
                let mut inputs = vec![&l.input, &l.gamma];
                inputs.extend(l.beta.as_ref());
                self.emit(
                    "LayerNormalization",
                    &inputs,
                    &l.out,
                    vec![("axis", Attr::Int(-1)), ("epsilon", Attr::Float(eps))],
                );
            }
            M::Linear(l) => {
                let x = self.name(&l.x);
                let w = self.name(&l.weight);
                let out = self.name(&l.out);
                match &l.bias {
                    None => self.g.node("MatMul", vec![x, w], vec![out], vec![]),
                    Some(bias) => {
                        let product = self.g.fresh("linear");
                        self.g
                            .node("MatMul", vec![x, w], vec![product.clone()], vec![]);
                        let bias = self.name(bias);
                        self.g.node("Add", vec![product, bias], vec![out], vec![]);
                    }
                }
            }
            _ => return Err(self.unsupported("no ONNX lowering for this operation")),
        }
        Ok(())
    }
}

//! ROS message definitions, the text a ROS1 bag's connection records, an MCAP schema
//! (`ros2msg`) and a rosbag2 SQLite `message_definitions` table carry: parsed far enough to find
//! one numeric field of a message by its path, as `--voltage /status:left_driver.voltage`
//! names it, and to read that field without code for the message's type.

use std::collections::BTreeMap;

/// A primitive ROS field type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Primitive {
    /// bool, int8, uint8, byte, char: one byte.
    Byte {
        /// int8.
        signed: bool,
    },
    /// int16, uint16.
    Int16 {
        /// int16.
        signed: bool,
    },
    /// int32, uint32.
    Int32 {
        /// int32.
        signed: bool,
    },
    /// int64, uint64.
    Int64 {
        /// int64.
        signed: bool,
    },
    /// float32.
    Float32,
    /// float64.
    Float64,
    /// string (and ROS2's bounded `string<=N`).
    String,
    /// ROS1 `time` and `duration`: two 32-bit words.
    Time,
}

impl Primitive {
    fn parse(name: &str) -> Option<Self> {
        let name = name.split("<=").next().unwrap_or(name);
        Some(match name {
            "bool" | "uint8" | "byte" | "char" => Primitive::Byte { signed: false },
            "int8" => Primitive::Byte { signed: true },
            "int16" => Primitive::Int16 { signed: true },
            "uint16" => Primitive::Int16 { signed: false },
            "int32" => Primitive::Int32 { signed: true },
            "uint32" => Primitive::Int32 { signed: false },
            "int64" => Primitive::Int64 { signed: true },
            "uint64" => Primitive::Int64 { signed: false },
            "float32" => Primitive::Float32,
            "float64" => Primitive::Float64,
            "string" => Primitive::String,
            "time" | "duration" => Primitive::Time,
            _ => return None,
        })
    }

    /// Bytes of one value (the length word for a string).
    pub fn size(self) -> usize {
        match self {
            Primitive::Byte { .. } => 1,
            Primitive::Int16 { .. } => 2,
            Primitive::Int32 { .. } | Primitive::Float32 | Primitive::String => 4,
            Primitive::Int64 { .. } | Primitive::Float64 => 8,
            Primitive::Time => 4,
        }
    }

    /// Whether a value is one number.
    pub fn is_number(self) -> bool {
        !matches!(self, Primitive::String | Primitive::Time)
    }
}

/// What a field holds.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum FieldType {
    /// A primitive.
    Primitive(Primitive),
    /// A message, by its full name `pkg/Type`.
    Message(String),
}

/// How many values a field holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Count {
    /// One.
    One,
    /// A fixed-size array `[N]`.
    Fixed(usize),
    /// A sequence `[]` (or ROS2's bounded `[<=N]`), its length on the wire.
    Sequence,
}

/// One field of a message definition.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Field {
    /// Its name.
    pub name: String,
    /// Its type.
    pub ty: FieldType,
    /// How many.
    pub count: Count,
}

/// A message type with the types it depends on, as its definition text gives them.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Definitions {
    /// The message's own full name.
    pub root: String,
    /// Fields of every type, by full name.
    pub types: BTreeMap<String, Vec<Field>>,
}

/// A numeric field located in a message: the fields to walk through, by index, at each level.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldPath {
    /// Indices into the fields of the root, then of each nested message.
    pub indices: Vec<usize>,
    /// The field's primitive.
    pub primitive: Primitive,
}

/// `pkg/msg/Type` and `pkg/Type` as `pkg/Type`.
pub fn normalise(name: &str) -> String {
    let name = name.trim();
    match name.split('/').collect::<Vec<_>>()[..] {
        [pkg, "msg", ty] => format!("{pkg}/{ty}"),
        _ => name.to_string(),
    }
}

impl Definitions {
    /// Parses the definition `text` of message type `root` (ROS1's or ROS2's, with its
    /// dependencies after `===` lines and `MSG: pkg/Type`); the error names the first line
    /// that cannot be a field.
    pub fn parse(root: &str, text: &str) -> Result<Self, String> {
        let root = normalise(root);
        let mut types = BTreeMap::new();
        let mut current = root.clone();
        let mut fields = Vec::new();
        for (n, line) in text.lines().enumerate() {
            let line = line.split('#').next().unwrap_or("").trim();
            if line.starts_with("==") {
                types.insert(std::mem::take(&mut current), std::mem::take(&mut fields));
                continue;
            }
            if let Some(name) = line.strip_prefix("MSG:") {
                current = normalise(name);
                continue;
            }
            let tokens: Vec<&str> = line.split_whitespace().collect();
            if tokens.is_empty() {
                continue;
            }
            // `type NAME=value` and `type NAME = value` are constants, not fields.
            if line[tokens[0].len()..].contains('=') {
                continue;
            }
            if tokens.len() < 2 {
                return Err(format!("line {}: `{line}` is no `type name` field", n + 1));
            }
            let package = current.split('/').next().unwrap_or("");
            fields.push(field(tokens[0], tokens[1], package));
        }
        types.insert(current, fields);
        types.remove("");
        if !types.contains_key(&root) {
            return Err(format!("no fields of {root}"));
        }
        Ok(Definitions { root, types })
    }

    /// The field at the dotted `path` (`left_driver.voltage`): every step but the last a
    /// single nested message, the last a single number.
    pub fn locate(&self, path: &str) -> Result<FieldPath, String> {
        let mut ty = self.root.clone();
        let mut indices = Vec::new();
        let steps: Vec<&str> = path.split('.').collect();
        for (depth, step) in steps.iter().enumerate() {
            let fields = self
                .types
                .get(&ty)
                .ok_or_else(|| format!("the definition of {ty}, which the bag does not hold"))?;
            let names: Vec<&str> = fields.iter().map(|f| f.name.as_str()).collect();
            let index = names
                .iter()
                .position(|n| n == step)
                .ok_or_else(|| format!("a field `{step}` in {ty}; it has {}", names.join(", ")))?;
            indices.push(index);
            let field = &fields[index];
            if field.count != Count::One {
                return Err(format!("`{step}` of {ty} to be one value, not an array"));
            }
            let last = depth + 1 == steps.len();
            match (&field.ty, last) {
                (FieldType::Primitive(p), true) if p.is_number() => {
                    return Ok(FieldPath {
                        indices,
                        primitive: *p,
                    })
                }
                (FieldType::Message(next), false) => ty = next.clone(),
                (FieldType::Message(next), true) => {
                    return Err(format!(
                        "`{step}` of {ty} to be a number; it is a {next}: name one of its fields"
                    ))
                }
                (FieldType::Primitive(_), _) => {
                    return Err(format!("`{step}` of {ty} to be a number or a message"))
                }
            }
        }
        Err("a field path".into())
    }

    /// Whether the message begins with a std_msgs/Header (its stamp then times the field).
    pub fn has_header(&self) -> bool {
        self.types[&self.root]
            .first()
            .is_some_and(|f| f.ty == FieldType::Message("std_msgs/Header".into()))
    }
}

/// The field `name` of type `ty` (`float64`, `Header`, `pkg/Type[]`, `Type[4]`) in a message of
/// `package`.
fn field(ty: &str, name: &str, package: &str) -> Field {
    let (base, count) = match ty.split_once('[') {
        Some((base, rest)) => {
            let inside = rest.trim_end_matches(']');
            let count = if inside.is_empty() || inside.starts_with("<=") {
                Count::Sequence
            } else {
                inside.parse().map_or(Count::Sequence, Count::Fixed)
            };
            (base, count)
        }
        None => (ty, Count::One),
    };
    let ty = match Primitive::parse(base) {
        Some(p) => FieldType::Primitive(p),
        None if base == "Header" => FieldType::Message("std_msgs/Header".into()),
        None if base.contains('/') => FieldType::Message(normalise(base)),
        None => FieldType::Message(format!("{package}/{base}")),
    };
    Field {
        name: name.to_string(),
        ty,
        count,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// husky_msgs/HuskyStatus as a ROS1 bag's connection record gives it (abridged: the
    /// fields before the drivers' and a nested message for the path test).
    const STATUS: &str = "Header header\nuint64 uptime # ms\nfloat64 mcu_and_user_port_current\nDriver left_driver\nDriver right_driver\nuint8 FLAG_ON = 1\nbool[4] lights\n================\nMSG: std_msgs/Header\nuint32 seq\ntime stamp\nstring frame_id\n================\nMSG: husky_msgs/Driver\nfloat64 current\nfloat64 voltage\nfloat32[] temperatures\n";

    #[test]
    fn a_nested_field_is_found_by_its_dotted_path() {
        let defs = Definitions::parse("husky_msgs/msg/HuskyStatus", STATUS).unwrap();
        assert_eq!(defs.root, "husky_msgs/HuskyStatus");
        assert!(defs.has_header());
        let status = &defs.types["husky_msgs/HuskyStatus"];
        assert_eq!(status.len(), 6, "the constant is no field: {status:?}");
        assert_eq!(status[5].count, Count::Fixed(4));
        let voltage = defs.locate("right_driver.voltage").unwrap();
        assert_eq!(voltage.indices, vec![4, 1]);
        assert_eq!(voltage.primitive, Primitive::Float64);
        assert_eq!(
            defs.locate("uptime").unwrap().primitive,
            Primitive::Int64 { signed: false }
        );
        let wrong = defs.locate("left_driver.volts").unwrap_err();
        assert!(
            wrong.contains(
                "a field `volts` in husky_msgs/Driver; it has current, voltage, temperatures"
            ),
            "{wrong}"
        );
        let whole = defs.locate("left_driver").unwrap_err();
        assert!(whole.contains("it is a husky_msgs/Driver"), "{whole}");
        let array = defs.locate("lights").unwrap_err();
        assert!(array.contains("not an array"), "{array}");
    }
}

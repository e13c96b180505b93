//! The value tree produced by the dynamic decoder, and its JSON form.
//!
//! JSON mapping (used by `bag echo --json`): messages become objects with the ROS field names in
//! definition order; integers and finite floats become JSON numbers (`float32` printed with its
//! shortest `f32` representation); `uint8[]`/`byte[]`/`char[]` (fixed or sequence) become arrays
//! of numbers 0..=255; strings become JSON strings. JSON has no NaN or infinity, so non-finite
//! floats are written as the strings `"NaN"`, `"Infinity"` and `"-Infinity"`.
//!
//! Arrays and sequences of primitives are held as typed vectors ([`Value::F32s`],
//! [`Value::Bytes`], ...; decoded by bulk copies), not as one [`Value`] per element; their JSON
//! is the same as that of the equivalent [`Value::Array`]. [`Value::len`], [`Value::elem`],
//! [`Value::to_values`] and [`Value::as_f64s`] read elements of either form.

use std::sync::Arc;

use serde::ser::{SerializeMap, SerializeSeq};

use crate::schema::MessageType;

/// A decoded value.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// `bool`.
    Bool(bool),
    /// `int8`.
    I8(i8),
    /// `uint8`, `byte`, `char`.
    U8(u8),
    /// `int16`.
    I16(i16),
    /// `uint16`.
    U16(u16),
    /// `int32`.
    I32(i32),
    /// `uint32`.
    U32(u32),
    /// `int64`.
    I64(i64),
    /// `uint64`.
    U64(u64),
    /// `float32`.
    F32(f32),
    /// `float64`.
    F64(f64),
    /// `string` / `wstring`.
    String(String),
    /// `uint8`/`byte`/`char` arrays and sequences.
    Bytes(Vec<u8>),
    /// `bool` arrays and sequences.
    Bools(Vec<bool>),
    /// `int8` arrays and sequences.
    I8s(Vec<i8>),
    /// `int16` arrays and sequences.
    I16s(Vec<i16>),
    /// `uint16` arrays and sequences.
    U16s(Vec<u16>),
    /// `int32` arrays and sequences.
    I32s(Vec<i32>),
    /// `uint32` arrays and sequences.
    U32s(Vec<u32>),
    /// `int64` arrays and sequences.
    I64s(Vec<i64>),
    /// `uint64` arrays and sequences.
    U64s(Vec<u64>),
    /// `float32` arrays and sequences.
    F32s(Vec<f32>),
    /// `float64` arrays and sequences.
    F64s(Vec<f64>),
    /// Arrays and sequences of strings and messages.
    Array(Vec<Value>),
    /// A nested message.
    Message(MessageValue),
}

/// A decoded message: its type and the field values in definition order.
#[derive(Debug, Clone, PartialEq)]
pub struct MessageValue {
    /// The type (field names, constants).
    pub ty: Arc<MessageType>,
    /// One value per field of `ty`, in order.
    pub fields: Vec<Value>,
}

impl MessageValue {
    /// The value of field `name`.
    pub fn get(&self, name: &str) -> Option<&Value> {
        self.ty
            .fields
            .iter()
            .position(|f| f.name == name)
            .and_then(|i| self.fields.get(i))
    }
    /// Convert to a `serde_json::Value` object (the mapping of the module doc).
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::to_value(self).unwrap_or(serde_json::Value::Null)
    }
    /// Iterate `(field name, value)`.
    pub fn iter(&self) -> impl Iterator<Item = (&str, &Value)> {
        self.ty
            .fields
            .iter()
            .map(|f| f.name.as_str())
            .zip(self.fields.iter())
    }
}

impl Value {
    /// Field `name` of a message value.
    pub fn get(&self, name: &str) -> Option<&Value> {
        match self {
            Value::Message(m) => m.get(name),
            _ => None,
        }
    }
    /// Follow a dotted path of field names (`header.stamp.sec`).
    pub fn path(&self, path: &str) -> Option<&Value> {
        path.split('.').try_fold(self, |v, k| v.get(k))
    }
    /// Numeric value as f64 (integers converted, bool as 0/1).
    pub fn as_f64(&self) -> Option<f64> {
        Some(match *self {
            Value::Bool(b) => f64::from(u8::from(b)),
            Value::I8(v) => v.into(),
            Value::U8(v) => v.into(),
            Value::I16(v) => v.into(),
            Value::U16(v) => v.into(),
            Value::I32(v) => v.into(),
            Value::U32(v) => v.into(),
            Value::I64(v) => v as f64,
            Value::U64(v) => v as f64,
            Value::F32(v) => v.into(),
            Value::F64(v) => v,
            _ => return None,
        })
    }
    /// Integer value as i128 (None for floats and non-numbers).
    pub fn as_i128(&self) -> Option<i128> {
        Some(match *self {
            Value::Bool(b) => b.into(),
            Value::I8(v) => v.into(),
            Value::U8(v) => v.into(),
            Value::I16(v) => v.into(),
            Value::U16(v) => v.into(),
            Value::I32(v) => v.into(),
            Value::U32(v) => v.into(),
            Value::I64(v) => v.into(),
            Value::U64(v) => v.into(),
            _ => return None,
        })
    }
    /// Number of elements, for arrays and sequences (typed or not).
    pub fn len(&self) -> Option<usize> {
        Some(match self {
            Value::Bytes(v) => v.len(),
            Value::Bools(v) => v.len(),
            Value::I8s(v) => v.len(),
            Value::I16s(v) => v.len(),
            Value::U16s(v) => v.len(),
            Value::I32s(v) => v.len(),
            Value::U32s(v) => v.len(),
            Value::I64s(v) => v.len(),
            Value::U64s(v) => v.len(),
            Value::F32s(v) => v.len(),
            Value::F64s(v) => v.len(),
            Value::Array(v) => v.len(),
            _ => return None,
        })
    }
    /// Whether this is an array or sequence without elements (`false` for non-arrays).
    pub fn is_empty(&self) -> bool {
        self.len() == Some(0)
    }
    /// Element `i` of an array or sequence, as a scalar [`Value`] for typed arrays (so
    /// `v.elem(3)?.as_f64()` works on any numeric array).
    pub fn elem(&self, i: usize) -> Option<Value> {
        Some(match self {
            Value::Bytes(v) => Value::U8(*v.get(i)?),
            Value::Bools(v) => Value::Bool(*v.get(i)?),
            Value::I8s(v) => Value::I8(*v.get(i)?),
            Value::I16s(v) => Value::I16(*v.get(i)?),
            Value::U16s(v) => Value::U16(*v.get(i)?),
            Value::I32s(v) => Value::I32(*v.get(i)?),
            Value::U32s(v) => Value::U32(*v.get(i)?),
            Value::I64s(v) => Value::I64(*v.get(i)?),
            Value::U64s(v) => Value::U64(*v.get(i)?),
            Value::F32s(v) => Value::F32(*v.get(i)?),
            Value::F64s(v) => Value::F64(*v.get(i)?),
            Value::Array(v) => v.get(i)?.clone(),
            _ => return None,
        })
    }
    /// The elements of an array or sequence as [`Value`]s (typed arrays expanded).
    pub fn to_values(&self) -> Option<Vec<Value>> {
        match self {
            Value::Array(v) => Some(v.clone()),
            _ => (0..self.len()?).map(|i| self.elem(i)).collect(),
        }
    }
    /// The elements of a numeric array or sequence as f64 (see [`Value::as_f64`]).
    pub fn as_f64s(&self) -> Option<Vec<f64>> {
        fn conv<T: Copy>(v: &[T], f: impl Fn(T) -> f64) -> Option<Vec<f64>> {
            Some(v.iter().map(|x| f(*x)).collect())
        }
        match self {
            Value::Bytes(v) => conv(v, f64::from),
            Value::Bools(v) => conv(v, |b| f64::from(u8::from(b))),
            Value::I8s(v) => conv(v, f64::from),
            Value::I16s(v) => conv(v, f64::from),
            Value::U16s(v) => conv(v, f64::from),
            Value::I32s(v) => conv(v, f64::from),
            Value::U32s(v) => conv(v, f64::from),
            Value::I64s(v) => conv(v, |x| x as f64),
            Value::U64s(v) => conv(v, |x| x as f64),
            Value::F32s(v) => conv(v, f64::from),
            Value::F64s(v) => Some(v.clone()),
            Value::Array(v) => v.iter().map(Value::as_f64).collect(),
            _ => None,
        }
    }
    /// The string, for string values.
    pub fn as_str(&self) -> Option<&str> {
        match self {
            Value::String(s) => Some(s),
            _ => None,
        }
    }
    /// The nested message, for message values.
    pub fn as_message(&self) -> Option<&MessageValue> {
        match self {
            Value::Message(m) => Some(m),
            _ => None,
        }
    }
    /// Convert to a `serde_json::Value` (the mapping of the module doc).
    pub fn to_json(&self) -> serde_json::Value {
        // Serialization into serde_json::Value cannot fail for this type.
        serde_json::to_value(self).unwrap_or(serde_json::Value::Null)
    }
}

fn ser_f64<S: serde::Serializer>(v: f64, s: S) -> Result<S::Ok, S::Error> {
    if v.is_nan() {
        s.serialize_str("NaN")
    } else if v.is_infinite() {
        s.serialize_str(if v > 0.0 { "Infinity" } else { "-Infinity" })
    } else {
        s.serialize_f64(v)
    }
}

fn ser_f32<S: serde::Serializer>(v: f32, s: S) -> Result<S::Ok, S::Error> {
    if v.is_finite() {
        s.serialize_f32(v)
    } else {
        ser_f64(v.into(), s)
    }
}

fn plain_seq<S: serde::Serializer, T: serde::Serialize>(s: S, v: &[T]) -> Result<S::Ok, S::Error> {
    let mut seq = s.serialize_seq(Some(v.len()))?;
    for x in v {
        seq.serialize_element(x)?;
    }
    seq.end()
}

/// A `float32` element, serialized as [`Value::F32`] is.
struct F32(f32);
impl serde::Serialize for F32 {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        ser_f32(self.0, s)
    }
}

/// A `float64` element, serialized as [`Value::F64`] is.
struct F64(f64);
impl serde::Serialize for F64 {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        ser_f64(self.0, s)
    }
}

impl serde::Serialize for Value {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Value::Bool(v) => s.serialize_bool(*v),
            Value::I8(v) => s.serialize_i8(*v),
            Value::U8(v) => s.serialize_u8(*v),
            Value::I16(v) => s.serialize_i16(*v),
            Value::U16(v) => s.serialize_u16(*v),
            Value::I32(v) => s.serialize_i32(*v),
            Value::U32(v) => s.serialize_u32(*v),
            Value::I64(v) => s.serialize_i64(*v),
            Value::U64(v) => s.serialize_u64(*v),
            Value::F32(v) => ser_f32(*v, s),
            Value::F64(v) => ser_f64(*v, s),
            Value::String(v) => s.serialize_str(v),
            Value::Bytes(b) => plain_seq(s, b),
            Value::Bools(v) => plain_seq(s, v),
            Value::I8s(v) => plain_seq(s, v),
            Value::I16s(v) => plain_seq(s, v),
            Value::U16s(v) => plain_seq(s, v),
            Value::I32s(v) => plain_seq(s, v),
            Value::U32s(v) => plain_seq(s, v),
            Value::I64s(v) => plain_seq(s, v),
            Value::U64s(v) => plain_seq(s, v),
            Value::F32s(v) => {
                let mut seq = s.serialize_seq(Some(v.len()))?;
                for x in v {
                    seq.serialize_element(&F32(*x))?;
                }
                seq.end()
            }
            Value::F64s(v) => {
                let mut seq = s.serialize_seq(Some(v.len()))?;
                for x in v {
                    seq.serialize_element(&F64(*x))?;
                }
                seq.end()
            }
            Value::Array(a) => {
                let mut seq = s.serialize_seq(Some(a.len()))?;
                for x in a {
                    seq.serialize_element(x)?;
                }
                seq.end()
            }
            Value::Message(m) => m.serialize(s),
        }
    }
}

impl serde::Serialize for MessageValue {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut map = s.serialize_map(Some(self.fields.len()))?;
        for (k, v) in self.iter() {
            map.serialize_entry(k, v)?;
        }
        map.end()
    }
}

//! Messages as JSON text that keeps non-finite floats: `NaN`, `Infinity`, `-Infinity` literals,
//! the dialect of Python's `json` module and JSON5 (strict JSON has no way to write them, and
//! `serde_json` turns them into `null`).
//!
//! Entry point: [`to_json_text`]. Field names are the ROS field names; `float32` values are
//! written as the exact `float64` of the `float32` (so `0.1f32` is `0.10000000149011612`);
//! `uint8[]` is an array of numbers.

use std::fmt::Write as _;

use serde::Serialize;
use serde::ser::{self, Impossible};

/// A value that cannot be written (maps with non-string keys, enums with data).
#[derive(Debug, thiserror::Error)]
#[error("cannot write as JSON text: {0}")]
pub struct JsonTextError(String);

impl ser::Error for JsonTextError {
    fn custom<T: std::fmt::Display>(msg: T) -> Self {
        Self(msg.to_string())
    }
}

/// Writes `value` as one line of JSON text with NaN / Infinity literals.
pub fn to_json_text<T: Serialize + ?Sized>(value: &T) -> Result<String, JsonTextError> {
    let mut w = Writer { out: String::new() };
    value.serialize(&mut w)?;
    Ok(w.out)
}

struct Writer {
    out: String,
}

impl Writer {
    fn float(&mut self, v: f64) {
        if v.is_nan() {
            self.out.push_str("NaN");
        } else if v == f64::INFINITY {
            self.out.push_str("Infinity");
        } else if v == f64::NEG_INFINITY {
            self.out.push_str("-Infinity");
        } else {
            // Debug prints the shortest text that reads back to the same f64 (e.g. 1e-7, -0.0).
            let _ = write!(self.out, "{v:?}");
        }
    }

    fn string(&mut self, s: &str) {
        self.out
            .push_str(&serde_json::to_string(s).unwrap_or_else(|_| "\"\"".into()));
    }
}

/// Compound writer: remembers whether a separator is due.
struct Compound<'a> {
    w: &'a mut Writer,
    first: bool,
    close: char,
}

impl Compound<'_> {
    fn sep(&mut self) {
        if !self.first {
            self.w.out.push_str(", ");
        }
        self.first = false;
    }
}

macro_rules! int {
    ($($m:ident $t:ty),*) => {$(
        fn $m(self, v: $t) -> Result<(), JsonTextError> {
            let _ = write!(self.out, "{v}");
            Ok(())
        }
    )*};
}

impl<'a> ser::Serializer for &'a mut Writer {
    type Ok = ();
    type Error = JsonTextError;
    type SerializeSeq = Compound<'a>;
    type SerializeTuple = Compound<'a>;
    type SerializeTupleStruct = Compound<'a>;
    type SerializeTupleVariant = Impossible<(), JsonTextError>;
    type SerializeMap = Compound<'a>;
    type SerializeStruct = Compound<'a>;
    type SerializeStructVariant = Impossible<(), JsonTextError>;

    fn serialize_bool(self, v: bool) -> Result<(), JsonTextError> {
        self.out.push_str(if v { "true" } else { "false" });
        Ok(())
    }
    int!(serialize_i8 i8, serialize_i16 i16, serialize_i32 i32, serialize_i64 i64,
        serialize_u8 u8, serialize_u16 u16, serialize_u32 u32, serialize_u64 u64);
    fn serialize_f32(self, v: f32) -> Result<(), JsonTextError> {
        self.float(f64::from(v));
        Ok(())
    }
    fn serialize_f64(self, v: f64) -> Result<(), JsonTextError> {
        self.float(v);
        Ok(())
    }
    fn serialize_char(self, v: char) -> Result<(), JsonTextError> {
        self.string(v.encode_utf8(&mut [0; 4]));
        Ok(())
    }
    fn serialize_str(self, v: &str) -> Result<(), JsonTextError> {
        self.string(v);
        Ok(())
    }
    fn serialize_bytes(self, v: &[u8]) -> Result<(), JsonTextError> {
        self.out.push('[');
        for (i, b) in v.iter().enumerate() {
            if i > 0 {
                self.out.push_str(", ");
            }
            let _ = write!(self.out, "{b}");
        }
        self.out.push(']');
        Ok(())
    }
    fn serialize_none(self) -> Result<(), JsonTextError> {
        self.out.push_str("null");
        Ok(())
    }
    fn serialize_some<T: ?Sized + Serialize>(self, v: &T) -> Result<(), JsonTextError> {
        v.serialize(self)
    }
    fn serialize_unit(self) -> Result<(), JsonTextError> {
        self.out.push_str("null");
        Ok(())
    }
    fn serialize_unit_struct(self, _: &'static str) -> Result<(), JsonTextError> {
        self.out.push_str("{}");
        Ok(())
    }
    fn serialize_unit_variant(
        self,
        _: &'static str,
        _: u32,
        variant: &'static str,
    ) -> Result<(), JsonTextError> {
        self.string(variant);
        Ok(())
    }
    fn serialize_newtype_struct<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        v: &T,
    ) -> Result<(), JsonTextError> {
        v.serialize(self)
    }
    fn serialize_newtype_variant<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        _: u32,
        variant: &'static str,
        _: &T,
    ) -> Result<(), JsonTextError> {
        Err(JsonTextError(format!("enum variant with data {variant}")))
    }
    fn serialize_seq(self, _: Option<usize>) -> Result<Compound<'a>, JsonTextError> {
        self.out.push('[');
        Ok(Compound {
            w: self,
            first: true,
            close: ']',
        })
    }
    fn serialize_tuple(self, len: usize) -> Result<Compound<'a>, JsonTextError> {
        self.serialize_seq(Some(len))
    }
    fn serialize_tuple_struct(
        self,
        _: &'static str,
        len: usize,
    ) -> Result<Compound<'a>, JsonTextError> {
        self.serialize_seq(Some(len))
    }
    fn serialize_tuple_variant(
        self,
        _: &'static str,
        _: u32,
        variant: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleVariant, JsonTextError> {
        Err(JsonTextError(format!("enum variant with data {variant}")))
    }
    fn serialize_map(self, _: Option<usize>) -> Result<Compound<'a>, JsonTextError> {
        self.out.push('{');
        Ok(Compound {
            w: self,
            first: true,
            close: '}',
        })
    }
    fn serialize_struct(self, _: &'static str, _: usize) -> Result<Compound<'a>, JsonTextError> {
        self.serialize_map(None)
    }
    fn serialize_struct_variant(
        self,
        _: &'static str,
        _: u32,
        variant: &'static str,
        _: usize,
    ) -> Result<Self::SerializeStructVariant, JsonTextError> {
        Err(JsonTextError(format!("enum variant with data {variant}")))
    }
}

impl ser::SerializeSeq for Compound<'_> {
    type Ok = ();
    type Error = JsonTextError;
    fn serialize_element<T: ?Sized + Serialize>(&mut self, v: &T) -> Result<(), JsonTextError> {
        self.sep();
        v.serialize(&mut *self.w)
    }
    fn end(self) -> Result<(), JsonTextError> {
        self.w.out.push(self.close);
        Ok(())
    }
}

impl ser::SerializeTuple for Compound<'_> {
    type Ok = ();
    type Error = JsonTextError;
    fn serialize_element<T: ?Sized + Serialize>(&mut self, v: &T) -> Result<(), JsonTextError> {
        ser::SerializeSeq::serialize_element(self, v)
    }
    fn end(self) -> Result<(), JsonTextError> {
        ser::SerializeSeq::end(self)
    }
}

impl ser::SerializeTupleStruct for Compound<'_> {
    type Ok = ();
    type Error = JsonTextError;
    fn serialize_field<T: ?Sized + Serialize>(&mut self, v: &T) -> Result<(), JsonTextError> {
        ser::SerializeSeq::serialize_element(self, v)
    }
    fn end(self) -> Result<(), JsonTextError> {
        ser::SerializeSeq::end(self)
    }
}

impl ser::SerializeMap for Compound<'_> {
    type Ok = ();
    type Error = JsonTextError;
    fn serialize_key<T: ?Sized + Serialize>(&mut self, k: &T) -> Result<(), JsonTextError> {
        self.sep();
        let key = to_json_text(k)?;
        if !key.starts_with('"') {
            return Err(JsonTextError(format!("map key {key} is not a string")));
        }
        self.w.out.push_str(&key);
        self.w.out.push_str(": ");
        Ok(())
    }
    fn serialize_value<T: ?Sized + Serialize>(&mut self, v: &T) -> Result<(), JsonTextError> {
        v.serialize(&mut *self.w)
    }
    fn end(self) -> Result<(), JsonTextError> {
        self.w.out.push(self.close);
        Ok(())
    }
}

impl ser::SerializeStruct for Compound<'_> {
    type Ok = ();
    type Error = JsonTextError;
    fn serialize_field<T: ?Sized + Serialize>(
        &mut self,
        key: &'static str,
        v: &T,
    ) -> Result<(), JsonTextError> {
        self.sep();
        self.w.string(key);
        self.w.out.push_str(": ");
        v.serialize(&mut *self.w)
    }
    fn end(self) -> Result<(), JsonTextError> {
        self.w.out.push(self.close);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_non_finite_floats_and_ros_names() {
        let mut s = crate::sensor_msgs::LaserScan {
            angle_min: f32::NAN,
            angle_max: 0.1,
            ranges: vec![f32::INFINITY, f32::NEG_INFINITY, -0.0],
            ..Default::default()
        };
        s.header.frame_id = "l\"é".into();
        let t = to_json_text(&s).unwrap();
        assert!(t.contains("\"angle_min\": NaN"), "{t}");
        assert!(t.contains("\"angle_max\": 0.10000000149011612"), "{t}");
        assert!(t.contains("\"ranges\": [Infinity, -Infinity, -0.0]"), "{t}");
        assert!(t.contains("\"frame_id\": \"l\\\"é\""), "{t}");
        let img = crate::sensor_msgs::Image {
            data: vec![1, 255],
            ..Default::default()
        };
        assert!(to_json_text(&img).unwrap().contains("\"data\": [1, 255]"));
        let m = crate::visualization_msgs::Marker::default();
        assert!(to_json_text(&m).unwrap().contains("\"type\": 0"));
    }
}

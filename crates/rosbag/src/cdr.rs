//! Schema-driven CDR decoder (XCDR1 / plain CDR as ROS 2 writes it, both byte orders).
//!
//! The payload starts with the 4-byte encapsulation header (`00 01 00 00` little-endian,
//! `00 00 00 00` big-endian); alignment is relative to the byte after it. Up to 3 bytes of
//! trailing padding after the last field are accepted; more is an error, as is a payload that
//! ends early or a sequence length larger than the bytes that remain (checked before any
//! allocation). Bounds are enforced: `string<=N` (bytes), `wstring<=N` (UTF-16 code units)
//! and `T[<=N]` beyond their bound are errors naming the field. `wstring`/`wchar` use the
//! schema's [`crate::WideChars`] layout.

use crate::error::{Error, Place, Result};
use crate::schema::{ArrayKind, ElemType, Primitive, Schema, WideChars};
use crate::value::{MessageValue, Value};

struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
    le: bool,
    wide: WideChars,
}

/// Decoding failure before the field path is known.
struct Fail {
    offset: usize,
    cause: String,
    path: Vec<String>,
}

type R<T> = std::result::Result<T, Fail>;

impl<'a> Reader<'a> {
    fn fail<T>(&self, cause: impl Into<String>) -> R<T> {
        Err(Fail {
            offset: self.pos,
            cause: cause.into(),
            path: Vec::new(),
        })
    }
    fn remaining(&self) -> usize {
        self.buf.len().saturating_sub(self.pos)
    }
    fn align(&mut self, n: usize) -> R<()> {
        let rel = self.pos - 4;
        let pad = (n - rel % n) % n;
        if pad > self.remaining() {
            return self.fail(format!(
                "payload ends inside alignment padding ({} bytes left)",
                self.remaining()
            ));
        }
        self.pos += pad;
        Ok(())
    }
    fn take(&mut self, n: usize) -> R<&'a [u8]> {
        if n > self.remaining() {
            return self.fail(format!(
                "payload shorter than declared: need {n} bytes, {} left",
                self.remaining()
            ));
        }
        let s = &self.buf[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }
    fn arr<const N: usize>(&mut self) -> R<[u8; N]> {
        self.align(N)?;
        let s = self.take(N)?;
        let mut a = [0u8; N];
        a.copy_from_slice(s);
        if !self.le {
            a.reverse();
        }
        Ok(a)
    }
    fn u32(&mut self) -> R<u32> {
        Ok(u32::from_le_bytes(self.arr::<4>()?))
    }
    /// `wchar` as the integer type of its wire layout; other primitives unchanged.
    fn resolve(&self, p: Primitive) -> Primitive {
        match (p, self.wide) {
            (Primitive::WChar, WideChars::U32Units) => Primitive::U32,
            (Primitive::WChar, WideChars::U16Units) => Primitive::U16,
            (p, _) => p,
        }
    }
    fn prim(&mut self, p: Primitive) -> R<Value> {
        Ok(match p {
            Primitive::Bool => {
                let b = self.take(1)?[0];
                if b > 1 {
                    return Err(Fail {
                        offset: self.pos - 1,
                        cause: format!("bool byte is {b}, not 0 or 1"),
                        path: Vec::new(),
                    });
                }
                Value::Bool(b == 1)
            }
            Primitive::Byte | Primitive::Char | Primitive::U8 => Value::U8(self.take(1)?[0]),
            Primitive::I8 => Value::I8(self.take(1)?[0] as i8),
            Primitive::I16 => Value::I16(i16::from_le_bytes(self.arr()?)),
            Primitive::U16 => Value::U16(u16::from_le_bytes(self.arr()?)),
            Primitive::I32 => Value::I32(i32::from_le_bytes(self.arr()?)),
            Primitive::U32 => Value::U32(u32::from_le_bytes(self.arr()?)),
            Primitive::I64 => Value::I64(i64::from_le_bytes(self.arr()?)),
            Primitive::U64 => Value::U64(u64::from_le_bytes(self.arr()?)),
            Primitive::F32 => Value::F32(f32::from_le_bytes(self.arr()?)),
            Primitive::F64 => Value::F64(f64::from_le_bytes(self.arr()?)),
            Primitive::WChar => match self.wide {
                WideChars::U32Units => Value::U32(u32::from_le_bytes(self.arr()?)),
                WideChars::U16Units => Value::U16(u16::from_le_bytes(self.arr()?)),
            },
        })
    }
    fn string(&mut self, bound: Option<usize>) -> R<String> {
        let start = self.pos;
        let n = self.u32()? as usize;
        if n == 0 {
            // Some writers emit length 0 for the empty string (no terminator).
            return Ok(String::new());
        }
        let bytes = self.take(n)?;
        let (body, nul) = bytes.split_at(n - 1);
        if nul != [0] {
            return Err(Fail {
                offset: start,
                cause: "string not NUL-terminated".into(),
                path: vec![],
            });
        }
        if let Some(b) = bound
            && body.len() > b
        {
            return Err(Fail {
                offset: start,
                cause: format!("string of {} bytes exceeds bound {b}", body.len()),
                path: vec![],
            });
        }
        match std::str::from_utf8(body) {
            Ok(s) => Ok(s.to_string()),
            Err(e) => Err(Fail {
                offset: start,
                cause: format!("string is not UTF-8: {e}"),
                path: vec![],
            }),
        }
    }
    /// `wstring`: a `uint32` count of UTF-16 code units, then the units (4 or 2 bytes each,
    /// see [`WideChars`]), no terminator.
    fn wstring(&mut self, bound: Option<usize>) -> R<String> {
        let start = self.pos;
        let n = self.u32()? as usize;
        let unit = match self.wide {
            WideChars::U32Units => 4,
            WideChars::U16Units => 2,
        };
        if n > self.remaining() / unit {
            return self.fail(format!(
                "wstring of {n} code units longer than the {} bytes left",
                self.remaining()
            ));
        }
        if let Some(b) = bound
            && n > b
        {
            return Err(Fail {
                offset: start,
                cause: format!("wstring of {n} code units exceeds bound {b}"),
                path: vec![],
            });
        }
        let mut units = Vec::with_capacity(n);
        for _ in 0..n {
            let u = match self.wide {
                WideChars::U32Units => self.u32()?,
                WideChars::U16Units => u32::from(u16::from_le_bytes(self.arr()?)),
            };
            let Ok(u) = u16::try_from(u) else {
                return Err(Fail {
                    offset: self.pos - 4,
                    cause: format!("wstring unit {u:#x} is not a UTF-16 code unit"),
                    path: vec![],
                });
            };
            units.push(u);
        }
        String::from_utf16(&units).map_err(|e| Fail {
            offset: start,
            cause: format!("wstring is not UTF-16: {e}"),
            path: vec![],
        })
    }
}

fn with_path<T>(r: R<T>, seg: impl FnOnce() -> String) -> R<T> {
    r.map_err(|mut f| {
        f.path.push(seg());
        f
    })
}

fn elem(s: &Schema, rd: &mut Reader<'_>, e: &ElemType) -> R<Value> {
    match e {
        ElemType::Primitive(p) => rd.prim(*p),
        ElemType::String { bound } => rd.string(*bound).map(Value::String),
        ElemType::WString { bound } => rd.wstring(*bound).map(Value::String),
        ElemType::Message(i) => message(s, rd, *i).map(Value::Message),
    }
}

fn elem_min_size(s: &Schema, e: &ElemType) -> usize {
    match e {
        ElemType::Primitive(p) => p.size(),
        ElemType::String { .. } | ElemType::WString { .. } => 4,
        ElemType::Message(i) => s.min_size(*i),
    }
    .max(1)
}

fn array(s: &Schema, rd: &mut Reader<'_>, e: &ElemType, n: usize) -> R<Value> {
    if n.saturating_mul(elem_min_size(s, e)) > rd.remaining() {
        return rd.fail(format!(
            "array of {n} elements cannot fit in the {} bytes left",
            rd.remaining()
        ));
    }
    if let ElemType::Primitive(p) = e {
        return prim_array(rd, *p, n);
    }
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        out.push(with_path(elem(s, rd, e), || format!("[{i}]"))?);
    }
    Ok(Value::Array(out))
}

/// Little- or big-endian numbers of type `$t` from `$bytes` (a multiple of its size).
macro_rules! numbers {
    ($bytes:expr, $le:expr, $t:ty) => {{
        const W: usize = std::mem::size_of::<$t>();
        let chunks = $bytes.chunks_exact(W);
        let v: Vec<$t> = if $le {
            chunks
                .map(|c| <$t>::from_le_bytes(c.try_into().unwrap_or([0; W])))
                .collect()
        } else {
            chunks
                .map(|c| <$t>::from_be_bytes(c.try_into().unwrap_or([0; W])))
                .collect()
        };
        v
    }};
}

/// An array or sequence of `n` primitives, decoded by one bounds check and a bulk conversion
/// (CDR aligns the first element; the others follow without padding).
fn prim_array(rd: &mut Reader<'_>, p: Primitive, n: usize) -> R<Value> {
    if p == Primitive::WChar {
        return prim_array(rd, rd.resolve(p), n);
    }
    let size = p.size();
    if n > 0 && size > 1 {
        rd.align(size)?;
    }
    let start = rd.pos;
    let left = rd.remaining();
    let Ok(bytes) = rd.take(n.saturating_mul(size)) else {
        // name the first element that fails, as an element-wise decoder would: an invalid bool
        // among the bytes that are there, else the first element that does not fit
        if p == Primitive::Bool
            && let Some(i) = rd.buf[start..].iter().position(|&b| b > 1)
        {
            return Err(Fail {
                offset: start + i,
                cause: format!("bool byte is {}, not 0 or 1", rd.buf[start + i]),
                path: vec![format!("[{i}]")],
            });
        }
        let i = left / size;
        return Err(Fail {
            offset: start + i * size,
            cause: format!(
                "payload shorter than declared: need {size} bytes, {} left",
                left - i * size
            ),
            path: vec![format!("[{i}]")],
        });
    };
    let le = rd.le;
    Ok(match p {
        Primitive::U8 | Primitive::Byte | Primitive::Char => Value::Bytes(bytes.to_vec()),
        Primitive::Bool => {
            if let Some(i) = bytes.iter().position(|&b| b > 1) {
                return Err(Fail {
                    offset: start + i,
                    cause: format!("bool byte is {}, not 0 or 1", bytes[i]),
                    path: vec![format!("[{i}]")],
                });
            }
            Value::Bools(bytes.iter().map(|&b| b == 1).collect())
        }
        Primitive::I8 => Value::I8s(bytes.iter().map(|&b| b as i8).collect()),
        Primitive::I16 => Value::I16s(numbers!(bytes, le, i16)),
        Primitive::U16 => Value::U16s(numbers!(bytes, le, u16)),
        Primitive::I32 => Value::I32s(numbers!(bytes, le, i32)),
        Primitive::U32 => Value::U32s(numbers!(bytes, le, u32)),
        Primitive::I64 => Value::I64s(numbers!(bytes, le, i64)),
        Primitive::U64 => Value::U64s(numbers!(bytes, le, u64)),
        Primitive::F32 => Value::F32s(numbers!(bytes, le, f32)),
        Primitive::F64 => Value::F64s(numbers!(bytes, le, f64)),
        Primitive::WChar => return rd.fail("wchar array layout not resolved"),
    })
}

fn message(s: &Schema, rd: &mut Reader<'_>, idx: usize) -> R<MessageValue> {
    let ty = &s.types()[idx];
    if ty.fields.is_empty() {
        rd.take(1)?; // structure_needs_at_least_one_member
        return Ok(MessageValue {
            ty: ty.clone(),
            fields: Vec::new(),
        });
    }
    let mut fields = Vec::with_capacity(ty.fields.len());
    for f in &ty.fields {
        let v = match f.array {
            ArrayKind::Single => elem(s, rd, &f.elem),
            ArrayKind::Fixed(n) => array(s, rd, &f.elem, n),
            ArrayKind::Unbounded | ArrayKind::Bounded(_) => (|| {
                let n = rd.u32()? as usize;
                if let ArrayKind::Bounded(b) = f.array
                    && n > b
                {
                    return rd.fail(format!("sequence of {n} elements exceeds bound {b}"));
                }
                array(s, rd, &f.elem, n)
            })(),
        };
        fields.push(with_path(v, || f.name.clone())?);
    }
    Ok(MessageValue {
        ty: ty.clone(),
        fields,
    })
}

fn join_path(mut path: Vec<String>) -> String {
    path.reverse();
    let mut out = String::new();
    for seg in path {
        if !out.is_empty() && !seg.starts_with('[') {
            out.push('.');
        }
        out.push_str(&seg);
    }
    if out.is_empty() { "<root>".into() } else { out }
}

impl Schema {
    /// Decode a CDR payload (with its 4-byte encapsulation header) of the root type.
    ///
    /// Errors are [`Error::Cdr`] without a file; the bag layer adds the place with [`Error::at`].
    pub fn decode(&self, payload: &[u8]) -> Result<MessageValue> {
        let (v, used) = self.decode_prefix(payload)?;
        let left = payload.len() - used;
        if left > 3 {
            return Err(Error::Cdr {
                place: Place::default(),
                type_name: self.root().name.clone(),
                offset: used,
                field: "<end>".into(),
                cause: format!(
                    "{left} bytes left after the message (at most 3 bytes of padding allowed)"
                ),
            });
        }
        Ok(v)
    }

    /// Decode the message at the start of `payload` (with its encapsulation header) and return
    /// it with the number of bytes it occupies; bytes after it are not looked at (for buffers
    /// longer than the message, such as `rclpy.serialization` output with rmw_fastrtps).
    pub fn decode_prefix(&self, payload: &[u8]) -> Result<(MessageValue, usize)> {
        let err = |offset: usize, field: String, cause: String| Error::Cdr {
            place: Place::default(),
            type_name: self.root().name.clone(),
            offset,
            field,
            cause,
        };
        if payload.len() < 4 {
            return Err(err(
                0,
                "<header>".into(),
                format!(
                    "payload of {} bytes has no 4-byte CDR encapsulation header",
                    payload.len()
                ),
            ));
        }
        let le = match (payload[0], payload[1]) {
            (0, 1) | (0, 3) => true,
            (0, 0) | (0, 2) => false,
            (a, b) => {
                return Err(err(
                    0,
                    "<header>".into(),
                    format!("unsupported CDR encapsulation {a:#04x} {b:#04x} (expected plain CDR)"),
                ));
            }
        };
        let mut rd = Reader {
            buf: payload,
            pos: 4,
            le,
            wide: self.wide_chars(),
        };
        let v = message(self, &mut rd, self.root_index())
            .map_err(|f| err(f.offset, join_path(f.path), f.cause))?;
        Ok((v, rd.pos))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn schema() -> Schema {
        Schema::parse(
            "t/msg/T",
            "int8 a\nfloat64 b\nstring s\nuint8[] bytes\nfloat32[2] f\nInner[] inner\n\
             ================\nMSG: t/Inner\nint16 x\n",
        )
        .unwrap()
    }

    fn payload() -> Vec<u8> {
        let mut p = vec![0, 1, 0, 0];
        p.push(0xff); // a = -1
        p.extend([0; 7]); // align 8
        p.extend(2.5f64.to_le_bytes());
        p.extend(3u32.to_le_bytes());
        p.extend(b"hi\0");
        p.push(0); // align 4
        p.extend(2u32.to_le_bytes());
        p.extend([7, 8]);
        p.extend([0, 0]); // align 4
        p.extend(f32::NAN.to_le_bytes());
        p.extend(f32::INFINITY.to_le_bytes());
        p.extend(1u32.to_le_bytes());
        p.extend(5i16.to_le_bytes());
        p
    }

    #[test]
    fn decodes_and_json() {
        let s = schema();
        let mut p = payload();
        p.extend([0, 0]); // padding
        let v = s.decode(&p).unwrap();
        assert_eq!(v.get("a"), Some(&Value::I8(-1)));
        assert_eq!(v.get("s").and_then(Value::as_str), Some("hi"));
        let j = serde_json::to_string(&v).unwrap();
        assert_eq!(
            j,
            r#"{"a":-1,"b":2.5,"s":"hi","bytes":[7,8],"f":["NaN","Infinity"],"inner":[{"x":5}]}"#
        );
    }

    #[test]
    fn short_and_long_payloads_fail() {
        let s = schema();
        let p = payload();
        for cut in 0..p.len() {
            let e = s.decode(&p[..cut]).unwrap_err().to_string();
            assert!(e.contains("CDR payload of t/msg/T"), "{e}");
        }
        let mut long = p.clone();
        long.extend([0; 4]);
        let e = s.decode(&long).unwrap_err().to_string();
        assert!(e.contains("4 bytes left after"), "{e}");
        // sequence length far beyond the payload
        let mut huge = p[..28].to_vec();
        huge.extend(u32::MAX.to_le_bytes());
        let e = s.decode(&huge).unwrap_err().to_string();
        assert!(e.contains("field bytes") && e.contains("cannot fit"), "{e}");
    }

    #[test]
    fn big_endian() {
        let s = Schema::parse("t/msg/U", "uint16 a\nuint32 b\n").unwrap();
        let v = s.decode(&[0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 2]).unwrap();
        assert_eq!(v.get("a"), Some(&Value::U16(1)));
        assert_eq!(v.get("b"), Some(&Value::U32(2)));
    }

    /// The element-wise decoding the bulk path replaced: one `prim` per element.
    fn elementwise(rd: &mut Reader<'_>, p: Primitive, n: usize) -> R<Vec<Value>> {
        (0..n).map(|_| rd.prim(p)).collect()
    }

    const PRIMS: [Primitive; 13] = [
        Primitive::Bool,
        Primitive::Byte,
        Primitive::Char,
        Primitive::I8,
        Primitive::U8,
        Primitive::I16,
        Primitive::U16,
        Primitive::I32,
        Primitive::U32,
        Primitive::I64,
        Primitive::U64,
        Primitive::F32,
        Primitive::F64,
    ];

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig { cases: 4096, ..Default::default() })]
        /// Typed arrays decode to the same elements, consume the same bytes and fail on the
        /// same inputs as element-wise decoding, for every primitive, both byte orders, any
        /// start offset (alignment) and arbitrary (also bool-invalid, short) payloads.
        #[test]
        fn bulk_arrays_equal_elementwise(
            pi in 0usize..13,
            n in 0usize..40,
            skip in 0usize..8,
            le in proptest::bool::ANY,
            body in proptest::collection::vec(0u8..=255, 0..400),
            bools01 in proptest::bool::ANY,
        ) {
            let p = PRIMS[pi];
            let mut buf = vec![0, u8::from(le), 0, 0];
            buf.extend(body.iter().map(|b| if bools01 && p == Primitive::Bool { b & 1 } else { *b }));
            let skip = skip.min(buf.len() - 4);
            let mut a = Reader { buf: &buf, pos: 4 + skip, le, wide: WideChars::U32Units };
            let mut b = Reader { buf: &buf, pos: 4 + skip, le, wide: WideChars::U32Units };
            let bulk = prim_array(&mut a, p, n);
            let each = if n > 0 && p.size() > 1 { b.align(p.size()) } else { Ok(()) }
                .and_then(|()| elementwise(&mut b, p, n));
            match (bulk, each) {
                (Ok(v), Ok(e)) => {
                    proptest::prop_assert_eq!(v.len(), Some(n));
                    let got = v.to_values().unwrap();
                    proptest::prop_assert_eq!(got.len(), e.len());
                    for (x, y) in got.iter().zip(&e) {
                        // bit-exact (NaN payloads included)
                        proptest::prop_assert_eq!(format!("{x:?}"), format!("{y:?}"));
                    }
                    proptest::prop_assert_eq!(a.pos, b.pos);
                    proptest::prop_assert_eq!(
                        serde_json::to_string(&v).unwrap(),
                        serde_json::to_string(&Value::Array(e)).unwrap()
                    );
                }
                (Err(x), Err(y)) => {
                    proptest::prop_assert_eq!(x.offset, y.offset);
                    proptest::prop_assert_eq!(x.cause, y.cause);
                }
                (x, y) => proptest::prop_assert!(false, "bulk {:?} vs element-wise {:?}", x.is_ok(), y.is_ok()),
            }
        }
    }

    #[test]
    fn typed_array_accessors() {
        let s = Schema::parse("t/msg/A", "int16[] a\nbool[2] b\nfloat64[] c\n").unwrap();
        let mut p = vec![0, 1, 0, 0];
        p.extend(2u32.to_le_bytes());
        p.extend((-2i16).to_le_bytes());
        p.extend(7i16.to_le_bytes());
        p.extend([1, 0]); // bools
        p.extend([0, 0]); // align 4
        p.extend(1u32.to_le_bytes()); // already 8-aligned after it
        p.extend(f64::NEG_INFINITY.to_le_bytes());
        let v = s.decode(&p).unwrap();
        assert_eq!(v.get("a"), Some(&Value::I16s(vec![-2, 7])));
        assert_eq!(v.get("b"), Some(&Value::Bools(vec![true, false])));
        let a = v.get("a").unwrap();
        assert_eq!(a.elem(1).and_then(|e| e.as_f64()), Some(7.0));
        assert_eq!(a.elem(2), None);
        assert_eq!(a.as_f64s(), Some(vec![-2.0, 7.0]));
        assert!(!a.is_empty());
        assert_eq!(Value::I8(1).len(), None);
        assert_eq!(
            serde_json::to_string(&v).unwrap(),
            r#"{"a":[-2,7],"b":[true,false],"c":["-Infinity"]}"#
        );
        // a bad bool names the element
        let mut bad = p.clone();
        bad[12] = 2;
        let e = s.decode(&bad).unwrap_err().to_string();
        assert!(e.contains("b[0]") && e.contains("bool byte is 2"), "{e}");
    }

    /// `wstring` / `wchar` in both layouts (rmw_fastrtps: 4-byte units, checked against
    /// rclpy in the root tests; XTypes / rmw_cyclonedds: 2-byte units): UTF-16 code units,
    /// surrogate pairs joined, bad units and bounds rejected.
    #[test]
    fn wide_chars_both_layouts() {
        let text = "wstring w\nwchar c\nwchar[2] cs\nwstring<=2 b\n";
        let units: Vec<u16> = "a😀".encode_utf16().collect(); // 3 units
        for wide in [WideChars::U32Units, WideChars::U16Units] {
            let s = Schema::parse("t/msg/W", text)
                .unwrap()
                .with_wide_chars(wide);
            assert_eq!(s.wide_chars(), wide);
            let unit = |p: &mut Vec<u8>, u: u16| match wide {
                WideChars::U32Units => p.extend(u32::from(u).to_le_bytes()),
                WideChars::U16Units => p.extend(u.to_le_bytes()),
            };
            let align = |p: &mut Vec<u8>, n: usize| {
                while !(p.len() - 4).is_multiple_of(n) {
                    p.push(0);
                }
            };
            let w = if wide == WideChars::U32Units { 4 } else { 2 };
            let mut p = vec![0, 1, 0, 0];
            p.extend(3u32.to_le_bytes());
            for u in &units {
                unit(&mut p, *u);
            }
            align(&mut p, w);
            unit(&mut p, 0x41);
            align(&mut p, w);
            unit(&mut p, 0x42);
            unit(&mut p, 0xe9);
            align(&mut p, 4);
            let ok_end = p.len();
            p.extend(2u32.to_le_bytes());
            unit(&mut p, 0x78);
            unit(&mut p, 0x79);
            let v = s.decode(&p).unwrap();
            assert_eq!(v.get("w").and_then(Value::as_str), Some("a😀"));
            let (c, cs) = (v.get("c").unwrap(), v.get("cs").unwrap());
            assert_eq!(c.as_f64(), Some(65.0));
            assert_eq!(cs.as_f64s(), Some(vec![66.0, 233.0]));
            assert_eq!(
                serde_json::to_string(&v).unwrap(),
                r#"{"w":"a😀","c":65,"cs":[66,233],"b":"xy"}"#
            );
            // bound: 3 units in a wstring<=2
            let mut long = p[..ok_end].to_vec();
            long.extend(3u32.to_le_bytes());
            for u in [0x78, 0x79, 0x7a] {
                unit(&mut long, u);
            }
            let e = s.decode(&long).unwrap_err().to_string();
            assert!(
                e.contains("field b") || e.contains(" b:") || e.contains("b "),
                "{e}"
            );
            assert!(e.contains("exceeds bound 2"), "{e}");
            // a lone surrogate is not UTF-16
            let mut bad = vec![0, 1, 0, 0];
            bad.extend(1u32.to_le_bytes());
            unit(&mut bad, 0xd83d);
            let s1 = Schema::parse("t/msg/V", "wstring w\n")
                .unwrap()
                .with_wide_chars(wide);
            let e = s1.decode(&bad).unwrap_err().to_string();
            assert!(e.contains("not UTF-16"), "{e}");
        }
        // a 4-byte unit above 0xffff
        let s1 = Schema::parse("t/msg/V", "wstring w\n").unwrap();
        let mut bad = vec![0, 1, 0, 0];
        bad.extend(1u32.to_le_bytes());
        bad.extend(0x1f600u32.to_le_bytes());
        let e = s1.decode(&bad).unwrap_err().to_string();
        assert!(e.contains("not a UTF-16 code unit"), "{e}");
    }
}

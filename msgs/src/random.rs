//! Random message instances for property tests, fuzzing seeds and benchmarks.
//!
//! Entry point: [`random_message`]. It fills any serde-deserializable message struct through a
//! serde [`Deserializer`](serde::Deserializer) that invents values, so every type in this crate is
//! covered without a hand-written generator. Values include the awkward cases: NaN (with random
//! payloads), ±inf, ±0, subnormals, extreme integers, empty, short and long sequences, and
//! non-ASCII strings (never NUL, which CDR strings cannot carry).

use serde::de::{self, DeserializeOwned, DeserializeSeed, IntoDeserializer, SeqAccess, Visitor};

/// A small deterministic generator (SplitMix64).
#[derive(Debug, Clone)]
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    fn below(&mut self, n: u64) -> u64 {
        if n == 0 { 0 } else { self.next() % n }
    }
}

/// Knobs of [`random_message_with`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RandomConfig {
    /// Longest "long" sequence (only for sequences not nested in another sequence).
    pub max_long_len: usize,
    /// Longest string in characters.
    pub max_string_chars: usize,
}

impl Default for RandomConfig {
    fn default() -> Self {
        Self {
            max_long_len: 2000,
            max_string_chars: 40,
        }
    }
}

/// A random instance of `T` from `seed` (the same seed gives the same value).
pub fn random_message<T: DeserializeOwned>(seed: u64) -> T {
    random_message_with(seed, RandomConfig::default())
}

/// [`random_message`] with explicit limits.
pub fn random_message_with<T: DeserializeOwned>(seed: u64, config: RandomConfig) -> T {
    let mut g = Gen {
        rng: Rng(seed),
        config,
        seq_depth: 0,
    };
    T::deserialize(&mut g).expect("the random deserializer supports every message shape")
}

struct Gen {
    rng: Rng,
    config: RandomConfig,
    seq_depth: u32,
}

/// Errors cannot happen for message structs; this exists to satisfy serde.
#[derive(Debug)]
struct GenError(String);

impl std::fmt::Display for GenError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}
impl std::error::Error for GenError {}
impl de::Error for GenError {
    fn custom<T: std::fmt::Display>(msg: T) -> Self {
        Self(msg.to_string())
    }
}

const CHARS: &[char] = &[
    'a', 'b', 'z', 'A', 'Z', '0', '9', ' ', '_', '/', '"', '\\', '\n', '\t', 'é', 'ß', 'ü', 'λ',
    'Ж', '中', '文', '🤖', '😀', '\u{7f}', '\u{1}', '€', '°',
];

impl Gen {
    fn f64(&mut self) -> f64 {
        match self.rng.below(16) {
            0 => f64::NAN,
            1 => f64::INFINITY,
            2 => f64::NEG_INFINITY,
            3 => 0.0,
            4 => -0.0,
            5 => f64::MIN_POSITIVE / 4.0,
            6 => f64::MAX,
            7 => f64::from_bits(self.rng.next()),
            _ => (self.rng.next() as i64 as f64) / (1u64 << (self.rng.below(64))) as f64,
        }
    }

    fn f32(&mut self) -> f32 {
        match self.rng.below(16) {
            0 => f32::NAN,
            1 => f32::INFINITY,
            2 => f32::NEG_INFINITY,
            3 => 0.0,
            4 => -0.0,
            5 => f32::MIN_POSITIVE / 4.0,
            6 => f32::MAX,
            7 => f32::from_bits(self.rng.next() as u32),
            _ => ((self.rng.next() as i32) as f32) / (1u32 << self.rng.below(32)) as f32,
        }
    }

    fn int(&mut self) -> u64 {
        match self.rng.below(6) {
            0 => 0,
            1 => u64::MAX,
            2 => 1 << 63,
            3 => (1 << 63) - 1,
            _ => self.rng.next(),
        }
    }

    fn string(&mut self) -> String {
        let n = match self.rng.below(4) {
            0 => 0,
            _ => self.rng.below(self.config.max_string_chars as u64 + 1) as usize,
        };
        (0..n)
            .map(|_| CHARS[self.rng.below(CHARS.len() as u64) as usize])
            .collect()
    }

    fn seq_len(&mut self) -> usize {
        match self.rng.below(10) {
            0..=2 => 0,
            3 if self.seq_depth == 0 => {
                self.rng.below(self.config.max_long_len as u64 + 1) as usize
            }
            _ => 1 + self.rng.below(4) as usize,
        }
    }
}

struct Elements<'a> {
    g: &'a mut Gen,
    left: usize,
}

impl<'de> SeqAccess<'de> for Elements<'_> {
    type Error = GenError;
    fn next_element_seed<S: DeserializeSeed<'de>>(
        &mut self,
        seed: S,
    ) -> Result<Option<S::Value>, GenError> {
        if self.left == 0 {
            return Ok(None);
        }
        self.left -= 1;
        seed.deserialize(&mut *self.g).map(Some)
    }
    fn size_hint(&self) -> Option<usize> {
        Some(self.left)
    }
}

macro_rules! gen_int {
    ($($m:ident $v:ident $t:ty),*) => {$(
        fn $m<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, GenError> {
            let x = self.int() as $t;
            visitor.$v(x)
        }
    )*};
}

impl<'de> de::Deserializer<'de> for &mut Gen {
    type Error = GenError;

    fn deserialize_any<V: Visitor<'de>>(self, _visitor: V) -> Result<V::Value, GenError> {
        Err(GenError("random values need a typed target".into()))
    }
    fn deserialize_bool<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, GenError> {
        let b = self.rng.below(2) == 1;
        visitor.visit_bool(b)
    }
    gen_int!(deserialize_i8 visit_i8 i8, deserialize_i16 visit_i16 i16, deserialize_i32 visit_i32 i32,
        deserialize_i64 visit_i64 i64, deserialize_u8 visit_u8 u8, deserialize_u16 visit_u16 u16,
        deserialize_u32 visit_u32 u32, deserialize_u64 visit_u64 u64);
    fn deserialize_f32<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, GenError> {
        let x = self.f32();
        visitor.visit_f32(x)
    }
    fn deserialize_f64<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, GenError> {
        let x = self.f64();
        visitor.visit_f64(x)
    }
    fn deserialize_char<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, GenError> {
        visitor.visit_char('x')
    }
    fn deserialize_str<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, GenError> {
        let s = self.string();
        visitor.visit_string(s)
    }
    fn deserialize_string<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, GenError> {
        self.deserialize_str(visitor)
    }
    fn deserialize_bytes<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, GenError> {
        self.deserialize_byte_buf(visitor)
    }
    fn deserialize_byte_buf<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, GenError> {
        let n = self.seq_len();
        let bytes: Vec<u8> = (0..n).map(|_| self.rng.next() as u8).collect();
        visitor.visit_byte_buf(bytes)
    }
    fn deserialize_option<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, GenError> {
        visitor.visit_none()
    }
    fn deserialize_unit<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, GenError> {
        visitor.visit_unit()
    }
    fn deserialize_unit_struct<V: Visitor<'de>>(
        self,
        _n: &'static str,
        visitor: V,
    ) -> Result<V::Value, GenError> {
        visitor.visit_unit()
    }
    fn deserialize_newtype_struct<V: Visitor<'de>>(
        self,
        _n: &'static str,
        visitor: V,
    ) -> Result<V::Value, GenError> {
        visitor.visit_newtype_struct(self)
    }
    fn deserialize_seq<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, GenError> {
        let left = self.seq_len();
        self.seq_depth += 1;
        let r = visitor.visit_seq(Elements {
            g: &mut *self,
            left,
        });
        self.seq_depth -= 1;
        r
    }
    fn deserialize_tuple<V: Visitor<'de>>(
        self,
        len: usize,
        visitor: V,
    ) -> Result<V::Value, GenError> {
        visitor.visit_seq(Elements { g: self, left: len })
    }
    fn deserialize_tuple_struct<V: Visitor<'de>>(
        self,
        _n: &'static str,
        len: usize,
        visitor: V,
    ) -> Result<V::Value, GenError> {
        self.deserialize_tuple(len, visitor)
    }
    fn deserialize_map<V: Visitor<'de>>(self, _visitor: V) -> Result<V::Value, GenError> {
        Err(GenError("maps are not ROS messages".into()))
    }
    fn deserialize_struct<V: Visitor<'de>>(
        self,
        _n: &'static str,
        fields: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, GenError> {
        visitor.visit_seq(Elements {
            g: self,
            left: fields.len(),
        })
    }
    fn deserialize_enum<V: Visitor<'de>>(
        self,
        _n: &'static str,
        variants: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, GenError> {
        let i = self.rng.below(variants.len() as u64) as u32;
        visitor.visit_enum(i.into_deserializer())
    }
    fn deserialize_identifier<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, GenError> {
        visitor.visit_u32(0)
    }
    fn deserialize_ignored_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, GenError> {
        visitor.visit_unit()
    }
    fn is_human_readable(&self) -> bool {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sensor_msgs::LaserScan;
    use crate::visualization_msgs::MarkerArray;

    #[test]
    fn same_seed_same_value_and_variety() {
        let a: LaserScan = random_message(7);
        let b: LaserScan = random_message(7);
        assert_eq!(crate::to_cdr(&a), crate::to_cdr(&b));
        let lens: std::collections::HashSet<usize> = (0..200)
            .map(|s| random_message::<LaserScan>(s).ranges.len())
            .collect();
        assert!(
            lens.contains(&0) && lens.iter().any(|&l| l > 100),
            "{lens:?}"
        );
        let nan = (0..200).any(|s| random_message::<LaserScan>(s).angle_min.is_nan());
        assert!(nan);
        let non_ascii =
            (0..200).any(|s| !random_message::<LaserScan>(s).header.frame_id.is_ascii());
        assert!(non_ascii);
        let _: MarkerArray = random_message(3);
    }
}

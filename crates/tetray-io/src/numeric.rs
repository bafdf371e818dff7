//! Numbers as files store them: scalar types, byte orders, ASCII tokens, base64.

use base64::Engine;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum ByteOrder {
    Little,
    Big,
}

/// The fixed-size numeric types the formats share (VTK XML's `Int8` .. `Float64`, legacy VTK's `char` ..
/// `double`, PLOT3D's `int32` and `float32`/`float64`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum ScalarType {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    I64,
    U64,
    F32,
    F64,
}

impl ScalarType {
    pub(crate) fn size(self) -> usize {
        match self {
            ScalarType::I8 | ScalarType::U8 => 1,
            ScalarType::I16 | ScalarType::U16 => 2,
            ScalarType::I32 | ScalarType::U32 | ScalarType::F32 => 4,
            ScalarType::I64 | ScalarType::U64 | ScalarType::F64 => 8,
        }
    }

    pub(crate) fn is_float(self) -> bool {
        matches!(self, ScalarType::F32 | ScalarType::F64)
    }

    /// VTK XML's name of the type.
    pub(crate) fn from_vtk_xml(name: &str) -> Option<ScalarType> {
        Some(match name {
            "Int8" | "Char" => ScalarType::I8,
            "UInt8" | "UChar" => ScalarType::U8,
            "Int16" | "Short" => ScalarType::I16,
            "UInt16" | "UShort" => ScalarType::U16,
            "Int32" | "Int" => ScalarType::I32,
            "UInt32" | "UInt" => ScalarType::U32,
            "Int64" | "Long" => ScalarType::I64,
            "UInt64" | "ULong" => ScalarType::U64,
            "Float32" | "Float" => ScalarType::F32,
            "Float64" | "Double" => ScalarType::F64,
            _ => return None,
        })
    }

    /// VTK XML's name of the type, for messages.
    pub(crate) fn vtk_name(self) -> &'static str {
        match self {
            ScalarType::I8 => "Int8",
            ScalarType::U8 => "UInt8",
            ScalarType::I16 => "Int16",
            ScalarType::U16 => "UInt16",
            ScalarType::I32 => "Int32",
            ScalarType::U32 => "UInt32",
            ScalarType::I64 => "Int64",
            ScalarType::U64 => "UInt64",
            ScalarType::F32 => "Float32",
            ScalarType::F64 => "Float64",
        }
    }

    fn integer_range(self) -> (f64, f64) {
        match self {
            ScalarType::I8 => (i8::MIN as f64, i8::MAX as f64),
            ScalarType::U8 => (0.0, u8::MAX as f64),
            ScalarType::I16 => (i16::MIN as f64, i16::MAX as f64),
            ScalarType::U16 => (0.0, u16::MAX as f64),
            ScalarType::I32 => (i32::MIN as f64, i32::MAX as f64),
            ScalarType::U32 => (0.0, u32::MAX as f64),
            ScalarType::I64 => (i64::MIN as f64, i64::MAX as f64),
            ScalarType::U64 => (0.0, u64::MAX as f64),
            ScalarType::F32 | ScalarType::F64 => (f64::NEG_INFINITY, f64::INFINITY),
        }
    }
}

/// Decodes `bytes` (a whole number of values; any remainder is ignored) into `f64`s. Integers above 2^53
/// lose precision, which no index or scalar this crate reads can reach without being rejected anyway.
pub(crate) fn decode(bytes: &[u8], ty: ScalarType, order: ByteOrder) -> Vec<f64> {
    macro_rules! run {
        ($t:ty, $n:expr) => {
            bytes
                .chunks_exact($n)
                .map(|c| {
                    // The chunk has exactly $n bytes by chunks_exact, so the conversion cannot fail.
                    let a: [u8; $n] = c.try_into().expect("chunk of the type's size");
                    (match order {
                        ByteOrder::Little => <$t>::from_le_bytes(a),
                        ByteOrder::Big => <$t>::from_be_bytes(a),
                    }) as f64
                })
                .collect()
        };
    }
    match ty {
        ScalarType::I8 => bytes.iter().map(|&b| b as i8 as f64).collect(),
        ScalarType::U8 => bytes.iter().map(|&b| b as f64).collect(),
        ScalarType::I16 => run!(i16, 2),
        ScalarType::U16 => run!(u16, 2),
        ScalarType::I32 => run!(i32, 4),
        ScalarType::U32 => run!(u32, 4),
        ScalarType::I64 => run!(i64, 8),
        ScalarType::U64 => run!(u64, 8),
        ScalarType::F32 => run!(f32, 4),
        ScalarType::F64 => run!(f64, 8),
    }
}

/// One value of type `ty` at `offset`, or `None` past the end.
pub(crate) fn value_at(bytes: &[u8], offset: usize, ty: ScalarType, order: ByteOrder) -> Option<f64> {
    let end = offset.checked_add(ty.size())?;
    bytes.get(offset..end).map(|b| decode(b, ty, order)[0])
}

/// Parses one ASCII token as a value of type `ty`: integer types take integers in their range only.
pub(crate) fn parse_ascii(token: &[u8], ty: ScalarType) -> Option<f64> {
    let text = std::str::from_utf8(token).ok()?;
    if ty.is_float() {
        return text.parse::<f64>().ok();
    }
    let value = if let Ok(v) = text.parse::<i64>() { v as f64 } else { text.parse::<u64>().ok()? as f64 };
    let (lo, hi) = ty.integer_range();
    (lo..=hi).contains(&value).then_some(value)
}

/// Converts a stored value to a vertex index in `0..points`, or says what is wrong with it.
pub(crate) fn vertex_index(value: f64, points: usize) -> Result<u32, String> {
    if value.fract() != 0.0 || !value.is_finite() {
        return Err(format!("expected a point index, found {value}"));
    }
    if value < 0.0 {
        return Err(format!("point index {value} is negative"));
    }
    if value >= points as f64 {
        return Err(format!("point index {value} is out of range: there are {points} points"));
    }
    Ok(value as u32)
}

/// A count or size read from a header, as a non-negative integer.
pub(crate) fn parse_count(token: &[u8]) -> Option<u64> {
    if token.is_empty() || !token.iter().all(u8::is_ascii_digit) {
        return None;
    }
    std::str::from_utf8(token).ok()?.parse().ok()
}

/// Decodes base64 that may be several encodings one after the other (VTK encodes a compressed array's
/// header apart from its blocks, so padding can stand in the middle). Whitespace is ignored.
pub(crate) fn decode_base64(text: &[u8]) -> Result<Vec<u8>, String> {
    let clean: Vec<u8> = text.iter().copied().filter(|b| !b.is_ascii_whitespace()).collect();
    if clean.len() % 4 != 0 {
        return Err(format!("base64 text has {} characters, which is not a multiple of 4", clean.len()));
    }
    let engine = base64::engine::general_purpose::STANDARD;
    let mut out = Vec::with_capacity(clean.len() / 4 * 3);
    let mut start = 0;
    for group in (0..clean.len()).step_by(4) {
        let end = group + 4;
        if clean[group..end].contains(&b'=') || end == clean.len() {
            engine
                .decode_vec(&clean[start..end], &mut out)
                .map_err(|e| format!("invalid base64 (character {} of the array's encoded data): {e}", start + 1))?;
            start = end;
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decodes_both_orders() {
        let be = 1.5f32.to_be_bytes();
        let le = 1.5f32.to_le_bytes();
        assert_eq!(decode(&be, ScalarType::F32, ByteOrder::Big), vec![1.5]);
        assert_eq!(decode(&le, ScalarType::F32, ByteOrder::Little), vec![1.5]);
        assert_eq!(decode(&(-3i64).to_be_bytes(), ScalarType::I64, ByteOrder::Big), vec![-3.0]);
        assert_eq!(decode(&[255], ScalarType::I8, ByteOrder::Big), vec![-1.0]);
    }

    #[test]
    fn ascii_integers_are_checked_against_their_type() {
        assert_eq!(parse_ascii(b"255", ScalarType::U8), Some(255.0));
        assert_eq!(parse_ascii(b"256", ScalarType::U8), None);
        assert_eq!(parse_ascii(b"1.5", ScalarType::I32), None);
        assert_eq!(parse_ascii(b"1.5", ScalarType::F32), Some(1.5));
        assert!(parse_ascii(b"nan", ScalarType::F64).unwrap().is_nan());
        assert_eq!(parse_ascii(b"abc", ScalarType::F64), None);
    }

    #[test]
    fn vertex_indices_are_checked() {
        assert_eq!(vertex_index(3.0, 4), Ok(3));
        assert!(vertex_index(4.0, 4).unwrap_err().contains("out of range"));
        assert!(vertex_index(-1.0, 4).unwrap_err().contains("negative"));
        assert!(vertex_index(0.5, 4).is_err());
        assert!(vertex_index(f64::NAN, 4).is_err());
    }

    #[test]
    fn base64_with_padding_in_the_middle() {
        let engine = base64::engine::general_purpose::STANDARD;
        let joined = format!("{}{}", engine.encode([1u8, 2, 3, 4]), engine.encode([5u8, 6]));
        assert_eq!(decode_base64(joined.as_bytes()).unwrap(), vec![1, 2, 3, 4, 5, 6]);
        let one = engine.encode([1u8, 2, 3, 4, 5, 6]);
        assert_eq!(decode_base64(format!(" {one}\n").as_bytes()).unwrap(), vec![1, 2, 3, 4, 5, 6]);
        assert!(decode_base64(b"AB#D").is_err());
        assert!(decode_base64(b"ABC").is_err());
    }
}

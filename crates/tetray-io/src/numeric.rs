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
    use rayon::prelude::*;
    let size = ty.size();
    let mut out = tetray::memory::zeroed_for_filling(bytes.len() / size);
    // On all cores, each run of values straight into its place.
    out.par_chunks_mut(VALUES_PER_TASK).enumerate().for_each(|(task, dst)| {
        let first = task * VALUES_PER_TASK * size;
        decode_into(&bytes[first..first + dst.len() * size], ty, order, dst);
    });
    out
}

/// [`decode`] of `dst.len()` values into `dst`, one type- and order-specific loop each.
fn decode_into(bytes: &[u8], ty: ScalarType, order: ByteOrder, dst: &mut [f64]) {
    macro_rules! run {
        ($t:ty, $n:expr) => {{
            // The chunk has exactly $n bytes by chunks_exact, so the conversion cannot fail.
            let chunk = |c: &[u8]| -> [u8; $n] { c.try_into().expect("chunk of the type's size") };
            let values = bytes.chunks_exact($n).zip(dst.iter_mut());
            match order {
                ByteOrder::Little => values.for_each(|(c, d)| *d = <$t>::from_le_bytes(chunk(c)) as f64),
                ByteOrder::Big => values.for_each(|(c, d)| *d = <$t>::from_be_bytes(chunk(c)) as f64),
            }
        }};
    }
    match ty {
        ScalarType::I8 => run!(i8, 1),
        ScalarType::U8 => run!(u8, 1),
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

/// One stored number, exactly as the file has it (an integer type's value is not rounded through `f64`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Number {
    Signed(i64),
    Unsigned(u64),
    Float(f64),
}

impl Number {
    /// The number as a whole number below `limit` (an index, a count, a cell type), or `None`.
    #[inline(always)]
    pub(crate) fn whole_below(self, limit: u64) -> Option<u64> {
        match self {
            Number::Signed(v) => u64::try_from(v).ok().filter(|&v| v < limit),
            Number::Unsigned(v) => (v < limit).then_some(v),
            // `v < 2^64` keeps the cast exact; NaN fails every comparison.
            Number::Float(v) => {
                (v >= 0.0 && v.fract() == 0.0 && v < limit as f64 && v < 18446744073709551616.0).then_some(v as u64)
            }
        }
    }
}

/// A decoded array's values, as the reader found them: parsed from text, or the binary bytes of one
/// type in one byte order (borrowed from the file where they lie in it uncompressed), converted only by
/// the reader that knows what they must become, in one pass.
pub(crate) enum Values<'d> {
    Parsed(Vec<f64>),
    Binary { bytes: std::borrow::Cow<'d, [u8]>, ty: ScalarType, order: ByteOrder },
}

impl Values<'_> {
    /// Value `i` as an `f64` (for messages), or NaN past the end.
    pub(crate) fn get(&self, i: usize) -> f64 {
        match self {
            Values::Parsed(v) => v.get(i).copied().unwrap_or(f64::NAN),
            Values::Binary { bytes, ty, order } => {
                i.checked_mul(ty.size()).and_then(|o| value_at(bytes, o, *ty, *order)).unwrap_or(f64::NAN)
            }
        }
    }

    pub(crate) fn into_f64(self) -> Vec<f64> {
        match self {
            Values::Parsed(v) => v,
            Values::Binary { bytes, ty, order } => decode(&bytes, ty, order),
        }
    }

    /// Every value through `convert`, or the index of the first it refuses.
    pub(crate) fn map<T>(&self, convert: impl FnMut(Number) -> Option<T>) -> Result<Vec<T>, usize> {
        let mut out = Vec::new();
        self.map_extend(&mut out, convert)?;
        Ok(out)
    }

    /// As [`Self::map`], appending to `out`; what was appended before a refused value stays.
    pub(crate) fn map_extend<T>(
        &self,
        out: &mut Vec<T>,
        convert: impl FnMut(Number) -> Option<T>,
    ) -> Result<(), usize> {
        match self {
            Values::Parsed(v) => map_numbers(v.iter().map(|&x| Number::Float(x)), v.len(), out, convert),
            Values::Binary { bytes, ty, order } => decode_map(bytes, *ty, *order, out, convert),
        }
    }

    /// The values as points (3 each), or the index of the first value that is not finite.
    pub(crate) fn points(&self) -> Result<Vec<[f64; 3]>, usize> {
        let finite = |p: [f64; 3]| p.iter().all(|c| c.is_finite());
        let bad = |points: &[[f64; 3]]| {
            use rayon::prelude::*;
            points.par_iter().with_min_len(VALUES_PER_TASK).position_first(|&p| !finite(p))
        };
        let points = match self {
            Values::Binary { bytes, ty: ScalarType::F32, order } => triples::<4>(bytes, |a| f32_of(a, *order) as f64),
            Values::Binary { bytes, ty: ScalarType::F64, order } => triples::<8>(bytes, |a| f64_of(a, *order)),
            other => {
                let values = match other {
                    Values::Parsed(v) => std::borrow::Cow::Borrowed(v.as_slice()),
                    Values::Binary { bytes, ty, order } => std::borrow::Cow::Owned(decode(bytes, *ty, *order)),
                };
                values.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
            }
        };
        match bad(&points) {
            None => Ok(points),
            Some(p) => Err(3 * p + (0..3).find(|&a| !points[p][a].is_finite()).unwrap_or(0)),
        }
    }
}

/// Values per task of [`Values::map_parallel`]: large enough to cost more than handing them out.
const VALUES_PER_TASK: usize = 1 << 16;

impl Values<'_> {
    /// As [`Values::map`] for a conversion that needs no state, on all cores: the values are split into
    /// runs converted in parallel, each straight into its place in the result.
    pub(crate) fn map_parallel<T: Copy + Default + Send>(
        &self,
        convert: impl Fn(Number) -> Option<T> + Sync,
    ) -> Result<Vec<T>, usize> {
        self.map_parallel_indexed(|_, n| convert(n))
    }

    /// As [`Self::map_parallel`], `convert` given each value's index too.
    pub(crate) fn map_parallel_indexed<T: Copy + Default + Send>(
        &self,
        convert: impl Fn(usize, Number) -> Option<T> + Sync,
    ) -> Result<Vec<T>, usize> {
        use rayon::prelude::*;
        let (n, size) = match self {
            Values::Parsed(v) => (v.len(), 8),
            Values::Binary { bytes, ty, .. } => (bytes.len() / ty.size(), ty.size()),
        };
        let mut out = tetray::memory::zeroed_for_filling::<T>(n);
        let failed = out
            .par_chunks_mut(VALUES_PER_TASK)
            .enumerate()
            .filter_map(|(task, dst)| {
                let first = task * VALUES_PER_TASK;
                let result = match self {
                    Values::Parsed(v) => {
                        fill(v[first..first + dst.len()].iter().map(|&x| Number::Float(x)), first, dst, &convert)
                    }
                    Values::Binary { bytes, ty, order } => fill_decoded(
                        &bytes[first * size..(first + dst.len()) * size],
                        *ty,
                        *order,
                        first,
                        dst,
                        &convert,
                    ),
                };
                result.err().map(|i| first + i)
            })
            .min();
        match failed {
            Some(i) => Err(i),
            None => Ok(out),
        }
    }
}

/// Writes `convert` of each number into `dst` (as long as each other), or returns the index (from 0 in
/// `dst`) of the first it refuses; `convert` is given each number's index counted from `first`.
#[inline(always)]
fn fill<T>(
    numbers: impl Iterator<Item = Number>,
    first: usize,
    dst: &mut [T],
    convert: impl Fn(usize, Number) -> Option<T>,
) -> Result<(), usize> {
    for (i, (n, d)) in numbers.zip(dst.iter_mut()).enumerate() {
        match convert(first + i, n) {
            Some(v) => *d = v,
            None => return Err(i),
        }
    }
    Ok(())
}

/// [`fill`] from the bytes of values of `ty`, one type- and order-specific loop each.
pub(crate) fn fill_decoded<T>(
    bytes: &[u8],
    ty: ScalarType,
    order: ByteOrder,
    first: usize,
    dst: &mut [T],
    convert: impl Fn(usize, Number) -> Option<T>,
) -> Result<(), usize> {
    macro_rules! run {
        ($t:ty, $n:expr, $variant:ident, $wide:ty) => {{
            // The chunk has exactly $n bytes by chunks_exact, so the conversion cannot fail.
            let chunk = |c: &[u8]| -> [u8; $n] { c.try_into().expect("chunk of the type's size") };
            match order {
                ByteOrder::Little => fill(
                    bytes.chunks_exact($n).map(|c| Number::$variant(<$t>::from_le_bytes(chunk(c)) as $wide)),
                    first,
                    dst,
                    convert,
                ),
                ByteOrder::Big => fill(
                    bytes.chunks_exact($n).map(|c| Number::$variant(<$t>::from_be_bytes(chunk(c)) as $wide)),
                    first,
                    dst,
                    convert,
                ),
            }
        }};
    }
    match ty {
        ScalarType::I8 => run!(i8, 1, Signed, i64),
        ScalarType::U8 => run!(u8, 1, Unsigned, u64),
        ScalarType::I16 => run!(i16, 2, Signed, i64),
        ScalarType::U16 => run!(u16, 2, Unsigned, u64),
        ScalarType::I32 => run!(i32, 4, Signed, i64),
        ScalarType::U32 => run!(u32, 4, Unsigned, u64),
        ScalarType::I64 => run!(i64, 8, Signed, i64),
        ScalarType::U64 => run!(u64, 8, Unsigned, u64),
        ScalarType::F32 => run!(f32, 4, Float, f64),
        ScalarType::F64 => run!(f64, 8, Float, f64),
    }
}

#[inline(always)]
fn f32_of(a: [u8; 4], order: ByteOrder) -> f32 {
    match order {
        ByteOrder::Little => f32::from_le_bytes(a),
        ByteOrder::Big => f32::from_be_bytes(a),
    }
}

#[inline(always)]
fn f64_of(a: [u8; 8], order: ByteOrder) -> f64 {
    match order {
        ByteOrder::Little => f64::from_le_bytes(a),
        ByteOrder::Big => f64::from_be_bytes(a),
    }
}

/// `bytes` as triples of `N`-byte values, each converted by `value` (on all cores).
fn triples<const N: usize>(bytes: &[u8], value: impl Fn([u8; N]) -> f64 + Sync) -> Vec<[f64; 3]> {
    use rayon::prelude::*;
    let at = |c: &[u8], k: usize| -> [u8; N] {
        // `c` has 3 N bytes by chunks_exact, so each N-byte piece converts.
        c[k * N..(k + 1) * N].try_into().expect("a value's bytes")
    };
    let mut out = tetray::memory::zeroed_for_filling(bytes.len() / (3 * N));
    out.par_chunks_mut(VALUES_PER_TASK).zip(bytes.par_chunks(3 * N * VALUES_PER_TASK)).for_each(|(dst, src)| {
        for (d, c) in dst.iter_mut().zip(src.chunks_exact(3 * N)) {
            *d = [value(at(c, 0)), value(at(c, 1)), value(at(c, 2))];
        }
    });
    out
}

fn map_numbers<T>(
    numbers: impl Iterator<Item = Number>,
    len: usize,
    out: &mut Vec<T>,
    mut convert: impl FnMut(Number) -> Option<T>,
) -> Result<(), usize> {
    out.reserve(len);
    for (i, n) in numbers.enumerate() {
        match convert(n) {
            Some(v) => out.push(v),
            None => return Err(i),
        }
    }
    Ok(())
}

/// Decodes `bytes` as values of `ty` through `convert` (see [`Values::map`]), one type- and
/// order-specific loop each.
fn decode_map<T>(
    bytes: &[u8],
    ty: ScalarType,
    order: ByteOrder,
    out: &mut Vec<T>,
    convert: impl FnMut(Number) -> Option<T>,
) -> Result<(), usize> {
    macro_rules! run {
        ($t:ty, $n:expr, $variant:ident, $wide:ty) => {{
            let len = bytes.len() / $n;
            // The chunk has exactly $n bytes by chunks_exact, so the conversion cannot fail.
            let chunk = |c: &[u8]| -> [u8; $n] { c.try_into().expect("chunk of the type's size") };
            match order {
                ByteOrder::Little => map_numbers(
                    bytes.chunks_exact($n).map(|c| Number::$variant(<$t>::from_le_bytes(chunk(c)) as $wide)),
                    len,
                    out,
                    convert,
                ),
                ByteOrder::Big => map_numbers(
                    bytes.chunks_exact($n).map(|c| Number::$variant(<$t>::from_be_bytes(chunk(c)) as $wide)),
                    len,
                    out,
                    convert,
                ),
            }
        }};
    }
    match ty {
        ScalarType::I8 => run!(i8, 1, Signed, i64),
        ScalarType::U8 => run!(u8, 1, Unsigned, u64),
        ScalarType::I16 => run!(i16, 2, Signed, i64),
        ScalarType::U16 => run!(u16, 2, Unsigned, u64),
        ScalarType::I32 => run!(i32, 4, Signed, i64),
        ScalarType::U32 => run!(u32, 4, Unsigned, u64),
        ScalarType::I64 => run!(i64, 8, Signed, i64),
        ScalarType::U64 => run!(u64, 8, Unsigned, u64),
        ScalarType::F32 => run!(f32, 4, Float, f64),
        ScalarType::F64 => run!(f64, 8, Float, f64),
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

    #[test]
    fn whole_numbers_are_checked_exactly() {
        assert_eq!(Number::Signed(3).whole_below(4), Some(3));
        assert_eq!(Number::Signed(-1).whole_below(4), None);
        assert_eq!(Number::Unsigned(4).whole_below(4), None);
        assert_eq!(Number::Unsigned(u64::MAX).whole_below(u64::MAX), None);
        assert_eq!(Number::Float(2.0).whole_below(4), Some(2));
        for bad in [2.5, -0.5, f64::NAN, f64::INFINITY, 1e30] {
            assert_eq!(Number::Float(bad).whole_below(u64::MAX), None, "{bad}");
        }
    }

    #[test]
    fn the_parallel_conversion_equals_the_serial_one_and_names_the_first_bad_value() {
        let n = 3 * VALUES_PER_TASK + 17;
        for (ty, order) in [
            (ScalarType::I64, ByteOrder::Little),
            (ScalarType::U32, ByteOrder::Big),
            (ScalarType::F32, ByteOrder::Little),
        ] {
            let write = |v: u64| -> Vec<u8> {
                match (ty, order) {
                    (ScalarType::I64, _) => (v as i64).to_le_bytes().to_vec(),
                    (ScalarType::U32, _) => (v as u32).to_be_bytes().to_vec(),
                    _ => (v as f32).to_le_bytes().to_vec(),
                }
            };
            let mut bytes: Vec<u8> = (0..n as u64).flat_map(|i| write(i % 1000)).collect();
            let values = Values::Binary { bytes: bytes.clone().into(), ty, order };
            let convert = |v: Number| v.whole_below(1000).map(|i| i as u32);
            let parallel = values.map_parallel(convert).unwrap();
            assert_eq!(parallel, values.map(convert).unwrap());
            assert_eq!(parallel, (0..n as u32).map(|i| i % 1000).collect::<Vec<_>>());
            // Bad values in the last task and in the second: the second's is the one named.
            let size = ty.size();
            for at in [n - 1, VALUES_PER_TASK + 5] {
                bytes[at * size..(at + 1) * size].copy_from_slice(&write(5000));
                let values = Values::Binary { bytes: bytes.clone().into(), ty, order };
                assert_eq!(values.map_parallel(convert), Err(at), "{ty:?}");
                assert_eq!(values.map(convert), Err(at), "{ty:?}");
                assert_eq!(values.get(at), 5000.0);
            }
        }
        let parsed = Values::Parsed(vec![1.0, 2.0, 2.5]);
        assert_eq!(parsed.map_parallel(|v| v.whole_below(10)), Err(2));
    }

    #[test]
    fn points_decode_in_one_pass_and_name_the_first_non_finite_value() {
        let coords = [0.5f64, 1.0, 2.0, 3.0, f64::NAN, 5.0];
        for ty in [ScalarType::F32, ScalarType::F64, ScalarType::I16] {
            let bytes: Vec<u8> = coords
                .iter()
                .flat_map(|&c| match ty {
                    ScalarType::F32 => (c as f32).to_be_bytes().to_vec(),
                    ScalarType::F64 => c.to_be_bytes().to_vec(),
                    _ => (c as i16).to_be_bytes().to_vec(),
                })
                .collect();
            let values = Values::Binary { bytes: bytes.into(), ty, order: ByteOrder::Big };
            if ty == ScalarType::I16 {
                // NaN as an integer is 0: every point is finite.
                assert_eq!(values.points().unwrap(), vec![[0.0, 1.0, 2.0], [3.0, 0.0, 5.0]]);
            } else {
                assert_eq!(values.points(), Err(4), "{ty:?}");
            }
        }
        let ok = Values::Binary {
            bytes: 1.5f32.to_le_bytes().repeat(6).into(),
            ty: ScalarType::F32,
            order: ByteOrder::Little,
        };
        assert_eq!(ok.points().unwrap(), vec![[1.5; 3]; 2]);
    }
}

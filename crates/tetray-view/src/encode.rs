//! Frame encodings: JPEG for the coarse and refining frames (small and fast), PNG for final frames and
//! screenshots (lossless 8-bit), raw little-endian `f32` RGBA for sessions that want the exact floats, and
//! the binary frame envelope `[u32 LE N][N bytes JSON header][payload]`.

use serde_json::Value;

/// JPEG quality of coarse and refining frames: these are replaced within a fraction of a second, so size
/// (and encoding time) matters more than fidelity.
pub const JPEG_QUALITY: u8 = 80;

/// Why an image could not be encoded.
#[derive(Debug, thiserror::Error)]
#[error("cannot encode a {width}x{height} {format} image: {message}")]
pub struct EncodeError {
    pub format: &'static str,
    pub width: u32,
    pub height: u32,
    pub message: String,
}

/// Encodes 8-bit RGBA as a baseline JPEG (alpha dropped: a transparent background shows as black in
/// coarse frames; the final PNG keeps the alpha).
pub fn jpeg(rgba: &[u8], width: u32, height: u32, quality: u8) -> Result<Vec<u8>, EncodeError> {
    let error = |message: String| EncodeError { format: "jpeg", width, height, message };
    let (w, h) = match (u16::try_from(width), u16::try_from(height)) {
        (Ok(w), Ok(h)) if w > 0 && h > 0 => (w, h),
        _ => return Err(error("JPEG images are 1 to 65535 pixels a side".into())),
    };
    if rgba.len() != width as usize * height as usize * 4 {
        return Err(error(format!("{} bytes of RGBA given", rgba.len())));
    }
    let mut out = Vec::with_capacity(rgba.len() / 8);
    let mut encoder = jpeg_encoder::Encoder::new(&mut out, quality);
    // No chroma subsampling: coarse frames are small and scaled up 4-16 times, where 4:2:0 shows as
    // coloured blocks on the dark background; at these sizes full chroma costs little.
    encoder.set_sampling_factor(jpeg_encoder::SamplingFactor::F_1_1);
    encoder.encode(rgba, w, h, jpeg_encoder::ColorType::Rgba).map_err(|e| error(e.to_string()))?;
    Ok(out)
}

/// Encodes 8-bit RGBA as a PNG with fast compression (final frames are sent often; a screenshot file
/// written by `tetray render` uses the default compression, the pixels are the same).
pub fn png(rgba: &[u8], width: u32, height: u32) -> Result<Vec<u8>, EncodeError> {
    let error = |message: String| EncodeError { format: "png", width, height, message };
    if rgba.len() != width as usize * height as usize * 4 {
        return Err(error(format!("{} bytes of RGBA given", rgba.len())));
    }
    let mut out = Vec::with_capacity(rgba.len() / 4);
    {
        let mut encoder = ::png::Encoder::new(&mut out, width, height);
        encoder.set_color(::png::ColorType::Rgba);
        encoder.set_depth(::png::BitDepth::Eight);
        encoder.set_compression(::png::Compression::Fast);
        let mut writer = encoder.write_header().map_err(|e| error(e.to_string()))?;
        writer.write_image_data(rgba).map_err(|e| error(e.to_string()))?;
        writer.finish().map_err(|e| error(e.to_string()))?;
    }
    Ok(out)
}

/// The pixels as raw little-endian `f32` RGBA (premultiplied, row-major, top row first): 16 bytes a pixel.
pub fn rgba32f(pixels: &[[f32; 4]]) -> Vec<u8> {
    let mut out = Vec::with_capacity(pixels.len() * 16);
    for p in pixels {
        for c in p {
            out.extend_from_slice(&c.to_le_bytes());
        }
    }
    out
}

/// Reads [`rgba32f`] bytes back (for clients and tests); `None` when the length is not a multiple of 16.
pub fn decode_rgba32f(bytes: &[u8]) -> Option<Vec<[f32; 4]>> {
    if bytes.len() % 16 != 0 {
        return None;
    }
    let f = |b: &[u8]| f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
    Some(bytes.chunks_exact(16).map(|p| [f(&p[0..4]), f(&p[4..8]), f(&p[8..12]), f(&p[12..16])]).collect())
}

/// One binary message: `[u32 little-endian N][N bytes of UTF-8 JSON header][payload]`.
pub fn envelope(header: &Value, payload: &[u8]) -> Vec<u8> {
    let header = header.to_string();
    let mut out = Vec::with_capacity(4 + header.len() + payload.len());
    // A header is a few hundred bytes, far below 4 GiB.
    out.extend_from_slice(&(header.len() as u32).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(payload);
    out
}

/// Splits a binary message into its header and payload; `None` when it is not an envelope.
pub fn open_envelope(message: &[u8]) -> Option<(Value, &[u8])> {
    let n = u32::from_le_bytes(message.get(..4)?.try_into().ok()?) as usize;
    let header = message.get(4..4usize.checked_add(n)?)?;
    let header: Value = serde_json::from_slice(header).ok()?;
    Some((header, &message[4 + n..]))
}

/// The pixels of `full` (width `w`) at `x % stride == 0 && y % stride == 0`: ceil(w/stride) x
/// ceil(h/stride) pixels, the grid the progressive pass of that stride has completed.
pub fn subsample(full: &[[f32; 4]], w: u32, h: u32, stride: u32) -> (Vec<[f32; 4]>, u32, u32) {
    let (sw, sh) = (w.div_ceil(stride), h.div_ceil(stride));
    let mut out = Vec::with_capacity(sw as usize * sh as usize);
    for y in (0..h).step_by(stride as usize) {
        for x in (0..w).step_by(stride as usize) {
            out.push(full[(y * w + x) as usize]);
        }
    }
    (out, sw, sh)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn envelopes_and_floats_round_trip() {
        let header = serde_json::json!({"kind": "frame", "seq": 3});
        let message = envelope(&header, &[1, 2, 3]);
        let (h, payload) = open_envelope(&message).unwrap();
        assert_eq!(h, header);
        assert_eq!(payload, &[1, 2, 3]);
        assert!(open_envelope(&[9, 0, 0, 0, b'{']).is_none());
        let pixels = vec![[0.25, -1.0, f32::MIN_POSITIVE, 7.5]; 3];
        assert_eq!(decode_rgba32f(&rgba32f(&pixels)).unwrap(), pixels);
    }

    #[test]
    fn encoders_check_sizes_and_make_their_formats() {
        let rgba = vec![128u8; 5 * 3 * 4];
        let j = jpeg(&rgba, 5, 3, JPEG_QUALITY).unwrap();
        assert_eq!(&j[..2], &[0xff, 0xd8]);
        let p = png(&rgba, 5, 3).unwrap();
        assert_eq!(&p[1..4], b"PNG");
        assert!(jpeg(&rgba, 5, 4, 80).is_err() && png(&rgba, 4, 3).is_err() && jpeg(&[], 0, 0, 80).is_err());
    }

    #[test]
    fn subsampling_keeps_the_stride_grid() {
        let full: Vec<[f32; 4]> = (0..5 * 3).map(|i| [i as f32; 4]).collect();
        let (s, w, h) = subsample(&full, 5, 3, 2);
        assert_eq!((w, h), (3, 2));
        assert_eq!(s.iter().map(|p| p[0] as u32).collect::<Vec<_>>(), vec![0, 2, 4, 10, 12, 14]);
    }
}

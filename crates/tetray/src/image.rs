//! The rendered image and its files: 8-bit PNG for people, float `.npy` / `.pfm` for analysis.
//!
//! Pixels hold premultiplied colour and opacity as the integrator left them (the `bunyk` integrator can
//! leave opacity above 1; the float files keep it, the PNG clamps). Files are written beside their
//! destination and renamed into place, so a failed or interrupted write never leaves half a file.

use std::io::Write;
use std::path::Path;

/// A float RGBA image, row-major from the top-left, premultiplied colour.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<[f32; 4]>,
}

/// What the PNG shows behind the volume.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Background {
    /// Composite over this colour (RGB in [0, 1]); the PNG is opaque.
    Color([f64; 3]),
    /// Keep the opacity in the PNG's alpha channel (colour un-premultiplied).
    Transparent,
}

/// tetray's default background, [`crate::defaults::BACKGROUND`].
impl Default for Background {
    fn default() -> Self {
        Background::Color(crate::defaults::BACKGROUND)
    }
}

/// An error writing an image file.
#[derive(Debug, thiserror::Error)]
#[error("cannot write {path}: {source}")]
pub struct WriteError {
    pub path: String,
    #[source]
    pub source: std::io::Error,
}

fn to_u8(x: f64) -> u8 {
    (x.clamp(0.0, 1.0) * 255.0 + 0.5) as u8
}

impl Image {
    pub fn new(width: u32, height: u32) -> Image {
        Image { width, height, pixels: vec![[0.0; 4]; width as usize * height as usize] }
    }

    /// [`Image::new`], or an error when the memory is not there (instead of the allocator's abort).
    pub fn try_new(width: u32, height: u32) -> Result<Image, crate::memory::OutOfMemory> {
        let what = format!("a {width}x{height} float image");
        Ok(Image { width, height, pixels: crate::memory::try_zeroed(&what, width as usize * height as usize)? })
    }

    /// 8-bit RGBA bytes, row-major.
    pub fn to_rgba8(&self, background: Background) -> Vec<u8> {
        let mut out = Vec::with_capacity(self.pixels.len() * 4);
        rgba8_into(&self.pixels, background, &mut out);
        out
    }

    /// Encodes the image as an RGBA PNG.
    pub fn encode_png(&self, background: Background) -> Vec<u8> {
        let mut bytes = Vec::new();
        // Writing into a Vec cannot fail and the sizes match by construction.
        self.write_png(background, &mut bytes).expect("PNG into memory");
        bytes
    }

    /// Streams the image as an RGBA PNG, a row at a time (no full-image byte buffer).
    pub fn write_png(&self, background: Background, out: &mut dyn Write) -> std::io::Result<()> {
        let png_error = |e: png::EncodingError| std::io::Error::other(e.to_string());
        let mut encoder = png::Encoder::new(out, self.width, self.height);
        encoder.set_color(png::ColorType::Rgba);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder.write_header().map_err(png_error)?;
        let mut stream = writer.stream_writer().map_err(png_error)?;
        let mut row = Vec::with_capacity(self.width as usize * 4);
        for pixels in self.pixels.chunks(self.width.max(1) as usize) {
            row.clear();
            rgba8_into(pixels, background, &mut row);
            stream.write_all(&row)?;
        }
        stream.finish().map_err(png_error)
    }

    /// NumPy `.npy` (version 1.0) of shape (height, width, 4), little-endian float32.
    pub fn encode_npy(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(128 + self.pixels.len() * 16);
        self.write_npy(&mut out).expect("npy into memory");
        out
    }

    /// Streams the image as `.npy` (see [`Image::encode_npy`]).
    pub fn write_npy(&self, out: &mut dyn Write) -> std::io::Result<()> {
        let mut header =
            format!("{{'descr': '<f4', 'fortran_order': False, 'shape': ({}, {}, 4), }}", self.height, self.width);
        // Pad so that magic (6) + version (2) + length (2) + header + '\n' is a multiple of 64.
        while (10 + header.len() + 1) % 64 != 0 {
            header.push(' ');
        }
        header.push('\n');
        out.write_all(b"\x93NUMPY\x01\x00")?;
        out.write_all(&(header.len() as u16).to_le_bytes())?;
        out.write_all(header.as_bytes())?;
        for p in &self.pixels {
            for c in p {
                out.write_all(&c.to_le_bytes())?;
            }
        }
        Ok(())
    }

    /// Portable float map (`PF`, colour only, premultiplied), bottom row first as the format wants.
    pub fn encode_pfm(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(32 + self.pixels.len() * 12);
        self.write_pfm(&mut out).expect("pfm into memory");
        out
    }

    /// Streams the image as a portable float map (see [`Image::encode_pfm`]).
    pub fn write_pfm(&self, out: &mut dyn Write) -> std::io::Result<()> {
        write!(out, "PF\n{} {}\n-1.0\n", self.width, self.height)?;
        for row in (0..self.height as usize).rev() {
            for p in &self.pixels[row * self.width as usize..(row + 1) * self.width as usize] {
                for c in &p[..3] {
                    out.write_all(&c.to_le_bytes())?;
                }
            }
        }
        Ok(())
    }

    /// Writes the image, choosing the format from the extension: `.png`, `.npy` or `.pfm`. The file is
    /// streamed (no copy of the image in memory) and renamed into place when complete.
    pub fn save(&self, path: &Path, background: Background) -> Result<(), WriteError> {
        let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
        match ext.as_deref() {
            Some("png") => write_atomically_with(path, |w| self.write_png(background, w)),
            Some("npy") => write_atomically_with(path, |w| self.write_npy(w)),
            Some("pfm") => write_atomically_with(path, |w| self.write_pfm(w)),
            _ => Err(WriteError {
                path: path.display().to_string(),
                source: std::io::Error::new(
                    std::io::ErrorKind::InvalidInput,
                    "unknown image format; use .png, .npy or .pfm",
                ),
            }),
        }
    }
}

/// Appends the 8-bit RGBA bytes of `pixels`.
fn rgba8_into(pixels: &[[f32; 4]], background: Background, out: &mut Vec<u8>) {
    for p in pixels {
        let alpha = (p[3] as f64).clamp(0.0, 1.0);
        match background {
            Background::Color(bg) => {
                for k in 0..3 {
                    out.push(to_u8(p[k] as f64 + (1.0 - alpha) * bg[k]));
                }
                out.push(255);
            }
            Background::Transparent => {
                for k in 0..3 {
                    out.push(if alpha > 0.0 { to_u8(p[k] as f64 / alpha) } else { 0 });
                }
                out.push(to_u8(alpha));
            }
        }
    }
}

/// Writes `bytes` to a temporary file in `path`'s directory and renames it over `path`.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), WriteError> {
    write_atomically_with(path, |w| w.write_all(bytes))
}

/// Streams `fill` into a temporary file in `path`'s directory (buffered) and renames it over `path` once
/// it is complete and synced; on any error the temporary file is removed and `path` is untouched.
pub fn write_atomically_with(
    path: &Path,
    fill: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<(), WriteError> {
    let err = |source| WriteError { path: path.display().to_string(), source };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let name = path
        .file_name()
        .ok_or_else(|| err(std::io::Error::new(std::io::ErrorKind::InvalidInput, "not a file name")))?;
    let tmp = dir.join(format!(".{}.{}.partial", name.to_string_lossy(), std::process::id()));
    let result = (|| {
        let mut f = std::io::BufWriter::new(std::fs::File::create(&tmp)?);
        fill(&mut f)?;
        let f = f.into_inner().map_err(|e| e.into_error())?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(err)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn npy_header_is_aligned_and_png_decodes() {
        let mut img = Image::new(3, 2);
        img.pixels[1] = [0.25, 0.5, 0.0, 0.5];
        let npy = img.encode_npy();
        let hlen = u16::from_le_bytes([npy[8], npy[9]]) as usize;
        assert_eq!((10 + hlen) % 64, 0);
        assert_eq!(npy.len(), 10 + hlen + 6 * 16);
        let off = 10 + hlen + 16;
        assert_eq!(f32::from_le_bytes(npy[off..off + 4].try_into().unwrap()), 0.25);

        let png_bytes = img.encode_png(Background::Color([1.0, 1.0, 1.0]));
        let decoder = png::Decoder::new(std::io::Cursor::new(png_bytes));
        let mut reader = decoder.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        reader.next_frame(&mut buf).unwrap();
        // 0.25 + 0.5 * 1 = 0.75 -> 191; 0.5 + 0.5 -> 255; 0 + 0.5 -> 128.
        assert_eq!(&buf[4..8], &[191, 255, 128, 255]);
        assert_eq!(&buf[0..4], &[255, 255, 255, 255]);
    }

    #[test]
    fn unknown_extension_writes_nothing() {
        let dir = std::env::temp_dir().join(format!("tetray-image-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("out.bmp");
        assert!(Image::new(1, 1).save(&path, Background::default()).is_err());
        assert!(!path.exists());
        let path = dir.join("out.png");
        Image::new(1, 1).save(&path, Background::default()).unwrap();
        assert!(path.exists());
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1, "no temporary file left behind");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

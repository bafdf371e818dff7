//! Animation files for tetray: the frames of an orbit or a time series as one animated PNG, a GIF or an
//! MP4 (H.264) video, for `tetray render --frames`/`--time` and the Python package's `tetray.animate`.
//!
//! Every encoder is pure Rust, so no system program is needed: `png` writes APNG, `gif` quantises each
//! frame to its own 256-colour palette (NeuQuant, from `color_quant`), `less-avc` encodes H.264 and `mp4`
//! puts it in an MP4 container. `less-avc` codes every macroblock losslessly (I_PCM): the video is exact
//! up to the 4:2:0 colour conversion, standard H.264 Baseline (FFmpeg decodes it), but it is large (1.5
//! bytes per pixel per frame): make a small one from it with any transcoder when size matters.
//!
//! An [`AnimationFile`] is written to a temporary file beside the target and renamed into place once its
//! last frame is in: an error, or a caller that stops (Ctrl-C) and drops it, leaves no partial file.
//!
//! ```
//! use tetray_anim::{AnimationFile, OutputFormat};
//!
//! let dir = tempfile::tempdir().unwrap();
//! let path = dir.path().join("spin.gif");
//! let mut gif = AnimationFile::create(&path, OutputFormat::Gif, 2, 2, 2, 10).unwrap();
//! gif.add_frame(&[255; 16]).unwrap();
//! gif.add_frame(&[0, 0, 0, 255].repeat(4)).unwrap();
//! gif.finish().unwrap();
//! assert!(path.is_file());
//! ```

use std::fmt;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use tempfile::TempPath;

/// Why an animation file could not be made: the file and what went wrong.
#[derive(Debug)]
pub struct AnimationError {
    pub path: PathBuf,
    pub message: String,
}

impl fmt::Display for AnimationError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.path.display(), self.message)
    }
}

impl std::error::Error for AnimationError {}

fn error(path: &Path, message: impl Into<String>) -> AnimationError {
    AnimationError { path: path.to_path_buf(), message: message.into() }
}

/// What an output file holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OutputFormat {
    /// One PNG per frame (NAME_000.png, NAME_001.png, ... when there are several).
    Png,
    /// One animated PNG (lossless, 8-bit RGBA with alpha).
    Apng,
    /// One GIF (256 colours per frame, 1-bit transparency).
    Gif,
    /// One MP4 video, H.264 coded losslessly (large files; no alpha: needs a background colour).
    Mp4,
    /// The float image of each frame (.npy or .pfm, numbered as PNG frames are).
    Float,
}

impl OutputFormat {
    /// The format called `name` (`png`, `apng`, `gif`, `mp4`, `npy`, `pfm`; any case).
    pub fn from_name(name: &str) -> Option<OutputFormat> {
        match name.to_ascii_lowercase().as_str() {
            "png" => Some(OutputFormat::Png),
            "apng" => Some(OutputFormat::Apng),
            "gif" => Some(OutputFormat::Gif),
            "mp4" => Some(OutputFormat::Mp4),
            "npy" | "pfm" => Some(OutputFormat::Float),
            _ => None,
        }
    }

    /// `format` when given, else the one `path`'s extension names (`.png`, `.apng`, `.gif`, `.mp4`,
    /// `.npy`, `.pfm`); an unknown extension is an error that lists them.
    pub fn choose(path: &Path, format: Option<OutputFormat>) -> Result<OutputFormat, AnimationError> {
        if let Some(format) = format {
            return Ok(format);
        }
        let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
        match ext.as_deref() {
            Some("png") => Ok(OutputFormat::Png),
            Some("apng") => Ok(OutputFormat::Apng),
            Some("gif") => Ok(OutputFormat::Gif),
            Some("mp4") => Ok(OutputFormat::Mp4),
            Some("npy" | "pfm") => Ok(OutputFormat::Float),
            _ => Err(error(path, "unknown image format; use .png (frames), .apng, .gif, .mp4, .npy or .pfm")),
        }
    }

    /// Whether all frames go into one file.
    pub fn is_single_file(self) -> bool {
        !matches!(self, OutputFormat::Png | OutputFormat::Float)
    }

    /// Checks that frames of `width` x `height` fit the format (GIF sizes are 16-bit; H.264 4:2:0 needs
    /// even sizes; MP4 has no alpha), before anything is rendered.
    pub fn check(self, width: u32, height: u32, transparent: bool) -> Result<(), String> {
        match self {
            OutputFormat::Gif if width > u16::MAX as u32 || height > u16::MAX as u32 => {
                Err(format!("a GIF is at most 65535x65535 pixels; {width}x{height} is too large"))
            }
            OutputFormat::Mp4 if width % 2 == 1 || height % 2 == 1 => {
                Err(format!("an MP4 (H.264, 4:2:0) needs an even width and height; {width}x{height} is not"))
            }
            OutputFormat::Mp4 if transparent => {
                Err("an MP4 has no alpha channel: render over a background colour, or write .apng or .gif".into())
            }
            _ => Ok(()),
        }
    }
}

/// One file that receives the frames of an animation in order, in a temporary file until [`finish`].
///
/// [`finish`]: AnimationFile::finish
pub struct AnimationFile {
    target: PathBuf,
    /// Removed when dropped (an error, Ctrl-C): the target is never partly written.
    temp: TempPath,
    /// The temporary file, to sync once complete.
    file: File,
    encoder: Encoder,
    width: u32,
    height: u32,
    frames_expected: u32,
    frames_written: u32,
}

enum Encoder {
    /// Unbuffered: the png crate writes whole chunks, and returns no writer to flush at the end.
    Apng(png::Writer<File>),
    Gif {
        encoder: gif::Encoder<BufWriter<File>>,
        delay: u16,
    },
    Mp4(Box<Mp4Encoder>),
}

impl AnimationFile {
    /// Starts `target` (in `format`, which holds one file) for `frames` frames of `width` x `height` at
    /// `fps` frames per second, as a temporary file in the target's directory.
    pub fn create(
        target: &Path,
        format: OutputFormat,
        width: u32,
        height: u32,
        frames: u32,
        fps: u16,
    ) -> Result<AnimationFile, AnimationError> {
        format.check(width, height, false).map_err(|m| error(target, m))?;
        if frames == 0 || fps == 0 {
            return Err(error(target, "an animation needs at least one frame and one frame per second"));
        }
        let dir = match target.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        let name = target.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let io_error = |e: std::io::Error| error(target, format!("cannot write: {e}"));
        let prefix = format!(".{name}.");
        let mut builder = tempfile::Builder::new();
        builder.prefix(&prefix).suffix(".partial");
        // The mode a plain File::create gives (0666 less the umask), not tempfile's private 0600.
        #[cfg(unix)]
        builder.permissions(std::os::unix::fs::PermissionsExt::from_mode(0o666));
        let temp_file = builder.tempfile_in(dir).map_err(io_error)?;
        let file = temp_file.as_file().try_clone().map_err(io_error)?;
        let out = BufWriter::new(file.try_clone().map_err(io_error)?);
        let unbuffered = file.try_clone().map_err(io_error)?;
        let temp = temp_file.into_temp_path();
        let encoding = |e: String| error(target, format!("cannot write: {e}"));
        let encoder = match format {
            OutputFormat::Apng => {
                let mut encoder = png::Encoder::new(unbuffered, width, height);
                encoder.set_color(png::ColorType::Rgba);
                encoder.set_depth(png::BitDepth::Eight);
                // Zero plays: loop forever.
                encoder.set_animated(frames, 0).map_err(|e| encoding(e.to_string()))?;
                encoder.set_frame_delay(1, fps).map_err(|e| encoding(e.to_string()))?;
                Encoder::Apng(encoder.write_header().map_err(|e| encoding(e.to_string()))?)
            }
            OutputFormat::Gif => {
                let mut encoder =
                    gif::Encoder::new(out, width as u16, height as u16, &[]).map_err(|e| encoding(e.to_string()))?;
                encoder.set_repeat(gif::Repeat::Infinite).map_err(|e| encoding(e.to_string()))?;
                // GIF delays are in hundredths of a second.
                let delay = (100.0 / fps as f64).round().max(1.0) as u16;
                Encoder::Gif { encoder, delay }
            }
            OutputFormat::Mp4 => Encoder::Mp4(Box::new(Mp4Encoder::new(out, width, height, fps))),
            OutputFormat::Png | OutputFormat::Float => unreachable!("frames in files of their own"),
        };
        Ok(AnimationFile {
            target: target.to_path_buf(),
            temp,
            file,
            encoder,
            width,
            height,
            frames_expected: frames,
            frames_written: 0,
        })
    }

    /// Appends the next frame: 8-bit RGBA, row-major, of the size given to [`AnimationFile::create`].
    pub fn add_frame(&mut self, rgba: &[u8]) -> Result<(), AnimationError> {
        let target = &self.target;
        let encoding = |e: String| error(target, format!("cannot write: {e}"));
        if rgba.len() != self.width as usize * self.height as usize * 4 {
            return Err(error(
                target,
                format!("a frame of {} bytes is not {}x{} RGBA", rgba.len(), self.width, self.height),
            ));
        }
        if self.frames_written == self.frames_expected {
            return Err(error(target, format!("more than the {} frames announced", self.frames_expected)));
        }
        match &mut self.encoder {
            Encoder::Apng(writer) => writer.write_image_data(rgba).map_err(|e| encoding(e.to_string()))?,
            Encoder::Gif { encoder, delay } => {
                let (width, height) = (self.width as u16, self.height as u16);
                let mut pixels = rgba.to_vec();
                // Speed 10 of NeuQuant's 1..30: the gif crate's advised balance of quality and time.
                let mut frame = gif::Frame::from_rgba_speed(width, height, &mut pixels, 10);
                frame.delay = *delay;
                encoder.write_frame(&frame).map_err(|e| encoding(e.to_string()))?;
            }
            Encoder::Mp4(mp4) => mp4.add_frame(rgba).map_err(encoding)?,
        }
        self.frames_written += 1;
        Ok(())
    }

    /// Completes the file and renames it over the target. Fewer frames than announced is an error (and
    /// the temporary file is removed).
    pub fn finish(self) -> Result<PathBuf, AnimationError> {
        let AnimationFile { target, temp, file, encoder, frames_expected, frames_written, .. } = self;
        let encoding = |e: String| error(&target, format!("cannot write: {e}"));
        if frames_written != frames_expected {
            return Err(encoding(format!("{frames_written} of {frames_expected} frames written")));
        }
        let out = match encoder {
            Encoder::Apng(writer) => {
                writer.finish().map_err(|e| encoding(e.to_string()))?;
                None
            }
            Encoder::Gif { encoder, .. } => Some(encoder.into_inner().map_err(|e| encoding(e.to_string()))?),
            Encoder::Mp4(mp4) => Some(mp4.finish().map_err(encoding)?),
        };
        if let Some(out) = out {
            out.into_inner().map_err(|e| encoding(e.into_error().to_string()))?;
        }
        file.sync_all().map_err(|e| encoding(e.to_string()))?;
        temp.persist(&target).map_err(|e| encoding(e.error.to_string()))?;
        Ok(target)
    }
}

/// H.264 frames (from `less-avc`) in an MP4 container (from `mp4`). The encoder starts on the first frame,
/// which gives the sequence and picture parameter sets the container's `avcC` box holds.
struct Mp4Encoder {
    out: Option<BufWriter<File>>,
    writer: Option<mp4::Mp4Writer<BufWriter<File>>>,
    h264: Option<less_avc::LessEncoder>,
    width: u32,
    height: u32,
    fps: u16,
    frames: u64,
    /// Y, Cb and Cr planes, padded to whole macroblocks as `less-avc` wants.
    planes: YCbCrPlanes,
}

const TRACK_ID: u32 = 1;

impl Mp4Encoder {
    fn new(out: BufWriter<File>, width: u32, height: u32, fps: u16) -> Mp4Encoder {
        Mp4Encoder {
            out: Some(out),
            writer: None,
            h264: None,
            width,
            height,
            fps,
            frames: 0,
            planes: YCbCrPlanes::new(width, height),
        }
    }

    fn add_frame(&mut self, rgba: &[u8]) -> Result<(), String> {
        self.planes.fill(rgba);
        let image = self.planes.image();
        let nal = match &mut self.h264 {
            Some(h264) => h264.encode(&image).map_err(|e| e.to_string())?,
            None => {
                let (initial, h264) = less_avc::LessEncoder::new(&image).map_err(|e| e.to_string())?;
                self.h264 = Some(h264);
                let config = mp4::Mp4Config {
                    major_brand: "isom".parse().expect("a four-letter code"),
                    minor_version: 512,
                    compatible_brands: ["isom", "iso2", "avc1", "mp41"]
                        .iter()
                        .map(|b| b.parse().expect("a four-letter code"))
                        .collect(),
                    timescale: 1000,
                };
                let out = self.out.take().expect("the writer starts once");
                let mut writer = mp4::Mp4Writer::write_start(out, &config).map_err(|e| e.to_string())?;
                let track = mp4::TrackConfig {
                    track_type: mp4::TrackType::Video,
                    timescale: self.fps as u32,
                    language: "und".to_string(),
                    media_conf: mp4::MediaConfig::AvcConfig(mp4::AvcConfig {
                        width: self.width as u16,
                        height: self.height as u16,
                        seq_param_set: initial.sps.to_nal_unit(),
                        pic_param_set: initial.pps.to_nal_unit(),
                    }),
                };
                writer.add_track(&track).map_err(|e| e.to_string())?;
                self.writer = Some(writer);
                initial.frame
            }
        };
        // MP4 samples hold NAL units each prefixed with its 4-byte length (avcC's length size).
        let nal = nal.to_nal_unit();
        let mut bytes = Vec::with_capacity(nal.len() + 4);
        bytes.extend_from_slice(&(nal.len() as u32).to_be_bytes());
        bytes.extend_from_slice(&nal);
        let sample = mp4::Mp4Sample {
            start_time: self.frames,
            duration: 1,
            rendering_offset: 0,
            is_sync: true,
            bytes: bytes.into(),
        };
        let writer = self.writer.as_mut().expect("started above");
        writer.write_sample(TRACK_ID, &sample).map_err(|e| e.to_string())?;
        self.frames += 1;
        Ok(())
    }

    fn finish(self) -> Result<BufWriter<File>, String> {
        let mut writer = self.writer.ok_or("no frame to write")?;
        writer.write_end().map_err(|e| e.to_string())?;
        let mut out = writer.into_writer();
        out.flush().map_err(|e| e.to_string())?;
        Ok(out)
    }
}

/// 4:2:0 planes of full-range BT.601 YCbCr (what `less-avc` signals), padded to 16-pixel macroblocks.
struct YCbCrPlanes {
    width: u32,
    height: u32,
    luma_stride: usize,
    chroma_stride: usize,
    y: Vec<u8>,
    cb: Vec<u8>,
    cr: Vec<u8>,
}

impl YCbCrPlanes {
    fn new(width: u32, height: u32) -> YCbCrPlanes {
        let luma_stride = width.div_ceil(16) as usize * 16;
        let luma_rows = height.div_ceil(16) as usize * 16;
        let chroma_stride = luma_stride / 2;
        YCbCrPlanes {
            width,
            height,
            luma_stride,
            chroma_stride,
            y: vec![0; luma_stride * luma_rows],
            cb: vec![128; chroma_stride * luma_rows / 2],
            cr: vec![128; chroma_stride * luma_rows / 2],
        }
    }

    /// Converts an RGBA frame (alpha ignored: frames are composited over their background).
    fn fill(&mut self, rgba: &[u8]) {
        let (w, h) = (self.width as usize, self.height as usize);
        let rgb = |x: usize, y: usize| {
            let p = &rgba[(y * w + x) * 4..];
            [p[0] as f64, p[1] as f64, p[2] as f64]
        };
        for y in 0..h {
            for x in 0..w {
                let [r, g, b] = rgb(x, y);
                self.y[y * self.luma_stride + x] = to_u8(0.299 * r + 0.587 * g + 0.114 * b);
            }
        }
        // Chroma of each 2x2 block's mean colour.
        for cy in 0..h / 2 {
            for cx in 0..w / 2 {
                let mut sum = [0.0; 3];
                for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                    let c = rgb(2 * cx + dx, 2 * cy + dy);
                    (0..3).for_each(|k| sum[k] += c[k] / 4.0);
                }
                let [r, g, b] = sum;
                self.cb[cy * self.chroma_stride + cx] = to_u8(128.0 - 0.168736 * r - 0.331264 * g + 0.5 * b);
                self.cr[cy * self.chroma_stride + cx] = to_u8(128.0 + 0.5 * r - 0.418688 * g - 0.081312 * b);
            }
        }
    }

    fn image(&self) -> less_avc::ycbcr_image::YCbCrImage<'_> {
        use less_avc::ycbcr_image::{DataPlane, Planes, YCbCrImage};
        use less_avc::BitDepth;
        fn plane(data: &[u8], stride: usize) -> DataPlane<'_> {
            DataPlane { data, stride, bit_depth: BitDepth::Depth8 }
        }
        YCbCrImage {
            planes: Planes::YCbCr((
                plane(&self.y, self.luma_stride),
                plane(&self.cb, self.chroma_stride),
                plane(&self.cr, self.chroma_stride),
            )),
            width: self.width,
            height: self.height,
        }
    }
}

fn to_u8(v: f64) -> u8 {
    v.round().clamp(0.0, 255.0) as u8
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A frame whose pixels differ from frame to frame and across the image.
    fn frame(width: u32, height: u32, k: u32) -> Vec<u8> {
        let mut rgba = Vec::new();
        for y in 0..height {
            for x in 0..width {
                rgba.extend_from_slice(&[(x * 40 + k * 30) as u8, (y * 50) as u8, (k * 80) as u8, 255]);
            }
        }
        rgba
    }

    fn write(path: &Path, format: OutputFormat, frames: &[Vec<u8>], width: u32, height: u32) {
        let mut file = AnimationFile::create(path, format, width, height, frames.len() as u32, 10).unwrap();
        for f in frames {
            file.add_frame(f).unwrap();
        }
        assert_eq!(file.finish().unwrap(), path);
    }

    #[test]
    fn formats_come_from_the_extension_or_the_option() {
        let choose = |p: &str| OutputFormat::choose(Path::new(p), None);
        assert_eq!(choose("a.PNG").unwrap(), OutputFormat::Png);
        assert_eq!(choose("a.apng").unwrap(), OutputFormat::Apng);
        assert_eq!(choose("a.gif").unwrap(), OutputFormat::Gif);
        assert_eq!(choose("a.mp4").unwrap(), OutputFormat::Mp4);
        assert_eq!(choose("a.npy").unwrap(), OutputFormat::Float);
        let e = choose("a.avi").unwrap_err().to_string();
        assert!(e.contains("a.avi") && e.contains(".mp4"), "{e}");
        assert_eq!(OutputFormat::choose(Path::new("a.png"), Some(OutputFormat::Apng)).unwrap(), OutputFormat::Apng);
        assert!(OutputFormat::Mp4.check(5, 4, false).unwrap_err().to_string().contains("even"));
        assert!(OutputFormat::Mp4.check(4, 4, true).unwrap_err().to_string().contains("alpha"));
        assert!(OutputFormat::Gif.check(70000, 4, false).is_err() && OutputFormat::Gif.check(4, 4, true).is_ok());
    }

    #[test]
    fn apng_frames_decode_to_the_pixels_given() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.apng");
        let frames: Vec<Vec<u8>> = (0..3).map(|k| frame(6, 5, k)).collect();
        write(&path, OutputFormat::Apng, &frames, 6, 5);
        let mut reader = png::Decoder::new(std::io::BufReader::new(File::open(&path).unwrap())).read_info().unwrap();
        assert_eq!(reader.info().animation_control().unwrap().num_frames, 3);
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        for expected in &frames {
            let info = reader.next_frame(&mut buf).unwrap();
            assert_eq!((info.width, info.height), (6, 5));
            assert_eq!(&buf[..info.buffer_size()], &expected[..]);
        }
        // Only the target is left in the directory: the temporary file was renamed.
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(&path).unwrap().permissions().mode();
            assert_ne!(mode & 0o044, 0, "{mode:o}: as readable as a plain new file (umask 022)");
        }
    }

    #[test]
    fn gif_frames_decode_to_colours_close_to_those_given() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.gif");
        let frames: Vec<Vec<u8>> = (0..3).map(|k| frame(6, 5, k)).collect();
        write(&path, OutputFormat::Gif, &frames, 6, 5);
        let mut options = gif::DecodeOptions::new();
        options.set_color_output(gif::ColorOutput::RGBA);
        let mut decoder = options.read_info(File::open(&path).unwrap()).unwrap();
        let mut count = 0;
        while let Some(decoded) = decoder.read_next_frame().unwrap() {
            assert_eq!((decoded.width, decoded.height), (6, 5));
            let expected = &frames[count];
            // 30 distinct colours per frame fit a 256-colour palette: NeuQuant keeps them within a few levels.
            let worst = decoded.buffer.iter().zip(expected).map(|(a, b)| a.abs_diff(*b)).max().unwrap();
            assert!(worst <= 8, "frame {count}: a channel is {worst} levels off");
            count += 1;
        }
        assert_eq!(count, 3);
    }

    #[test]
    fn mp4_holds_one_avc_track_with_every_frame() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.mp4");
        let frames: Vec<Vec<u8>> = (0..3).map(|k| frame(34, 18, k)).collect();
        write(&path, OutputFormat::Mp4, &frames, 34, 18);
        let size = std::fs::metadata(&path).unwrap().len();
        let mp4 = mp4::Mp4Reader::read_header(std::io::BufReader::new(File::open(&path).unwrap()), size).unwrap();
        assert_eq!(mp4.tracks().len(), 1);
        let track = &mp4.tracks()[&TRACK_ID];
        assert_eq!((track.width(), track.height()), (34, 18));
        assert_eq!(track.sample_count(), 3);
        assert!(track.sequence_parameter_set().is_ok() && track.picture_parameter_set().is_ok());
    }

    #[test]
    fn an_unfinished_animation_leaves_no_file() {
        let dir = tempfile::tempdir().unwrap();
        for (name, format) in
            [("a.apng", OutputFormat::Apng), ("a.gif", OutputFormat::Gif), ("a.mp4", OutputFormat::Mp4)]
        {
            let path = dir.path().join(name);
            let mut file = AnimationFile::create(&path, format, 4, 4, 3, 10).unwrap();
            file.add_frame(&frame(4, 4, 0)).unwrap();
            drop(file);
            let mut file = AnimationFile::create(&path, format, 4, 4, 3, 10).unwrap();
            file.add_frame(&frame(4, 4, 0)).unwrap();
            assert!(file.finish().unwrap_err().to_string().contains("1 of 3 frames"));
        }
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }
}

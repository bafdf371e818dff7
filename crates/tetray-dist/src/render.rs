//! One image from many ranks: each renders the fragments of its own cells, the fragments travel to the
//! rank that owns their pixel's tile (direct send: tiles dealt out in turn, so that every rank gets a
//! share of the busy and the empty parts of the image), each tile owner sorts and composites its
//! pixels, and rank 0 gathers the finished tiles.
//!
//! ## Beyond a few hundred ranks: radix-k (designed, not built)
//! Direct send costs each rank a message to every other (N² messages a frame), and the tiles each rank
//! owns shrink as N grows. Radix-k (Peterka et al. 2009) factors N = k₁ k₂ … and composites in rounds:
//! in round i, groups of kᵢ ranks split the image region they share into kᵢ parts and each receives
//! the fragments of its part from the others of its group. Fragments cannot simply be composited inside
//! a group, since a run of another group's rank may lie between two of them in depth; but two runs that
//! abut (one's end is the other's start, within rounding: the ray crossed from one rank into the other)
//! compose exactly into one. So each round merges the sorted lists and coalesces abutting neighbours, a
//! pixel's list shrinks as the ranks holding its neighbouring runs meet, and the last round composites
//! what is left. Messages per rank fall from N - 1 to Σ (kᵢ - 1); `examples/traffic.rs` measures the
//! fragments per pixel that set the volume.

use crate::comm::Communicator;
use crate::fragment::{composite, render_fragments, supported, Fragment, FRAGMENT_BYTES};
use std::time::{Duration, Instant};
use tetray::image::Image;
use tetray::integrate::{AnyIntegrator, Integrator, IntegratorKind, PixelLight, Shading};
use tetray::{RenderError, RenderSettings, Scene};

/// Tile edge, in pixels, of the compositing work shared out among the ranks.
pub const TILE: u32 = 16;

/// Why a distributed frame failed.
#[derive(Debug, thiserror::Error)]
pub enum DistError {
    #[error(transparent)]
    Render(#[from] RenderError),
    #[error("distributed rendering composites the exact and MIP integrators only, not {0:?}")]
    Integrator(IntegratorKind),
    #[error("distributed rendering does not apply {0} yet")]
    Unsupported(&'static str),
    #[error("rank {rank}: {what}")]
    Protocol { rank: usize, what: String },
}

/// What one rank did for a frame.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RankStats {
    pub rank: usize,
    pub render: Duration,
    pub pack: Duration,
    pub exchange: Duration,
    pub composite: Duration,
    pub gather: Duration,
    pub fragments: usize,
    pub bytes_sent: usize,
    pub cell_steps: u64,
    pub failed_rays: u64,
    /// Pixels of this rank's tiles by how many fragments their ray had (the last bin: that many or more).
    pub fragments_per_pixel: [u64; 8],
}

impl RankStats {
    /// The figures as (name, JSON value) pairs, for a rank that holds `cells` cells: what `--stats`
    /// prints and `--stats-json` writes for each rank.
    pub fn figures(&self, cells: usize) -> Vec<(&'static str, String)> {
        vec![
            ("rank", self.rank.to_string()),
            ("cells", cells.to_string()),
            ("render_s", format!("{:.6}", self.render.as_secs_f64())),
            ("pack_s", format!("{:.6}", self.pack.as_secs_f64())),
            ("exchange_s", format!("{:.6}", self.exchange.as_secs_f64())),
            ("composite_s", format!("{:.6}", self.composite.as_secs_f64())),
            ("gather_s", format!("{:.6}", self.gather.as_secs_f64())),
            ("fragments", self.fragments.to_string()),
            ("bytes_sent", self.bytes_sent.to_string()),
            ("cell_steps", self.cell_steps.to_string()),
            ("failed_rays", self.failed_rays.to_string()),
            ("fragments_per_pixel", format!("{:?}", self.fragments_per_pixel)),
        ]
    }
}

/// `settings` with the range and the unit distance that the whole mesh gives (the defaults
/// [`Scene::mapping`] would take on one process), agreed by all ranks; and the field resolved by name.
pub fn resolve<C: Communicator>(
    comm: &C,
    scene: &Scene,
    settings: &RenderSettings,
) -> Result<RenderSettings, DistError> {
    let mut s = settings.clone();
    let field = match &settings.field {
        Some(name) => scene.mesh.field(name).map_err(RenderError::from)?,
        None => scene.mesh.default_field().ok_or(RenderError::NoField)?,
    };
    s.field = Some(field.name.clone());
    let (lo, hi) = field.finite_range().unwrap_or((f64::INFINITY, f64::NEG_INFINITY));
    let b = scene.mesh.bounds();
    let mine: Vec<u8> = [lo, hi, b.min[0], b.min[1], b.min[2], b.max[0], b.max[1], b.max[2]]
        .iter()
        .flat_map(|x| x.to_le_bytes())
        .collect();
    let all = comm.all_gather(mine);
    let value = |bytes: &[u8], k: usize| f64::from_le_bytes(bytes[8 * k..8 * k + 8].try_into().expect("8 bytes"));
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    let (mut min, mut max) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for (rank, bytes) in all.iter().enumerate() {
        if bytes.len() != 64 {
            return Err(DistError::Protocol { rank, what: format!("sent {} bytes of ranges, not 64", bytes.len()) });
        }
        lo = lo.min(value(bytes, 0));
        hi = hi.max(value(bytes, 1));
        for k in 0..3 {
            min[k] = min[k].min(value(bytes, 2 + k));
            max[k] = max[k].max(value(bytes, 5 + k));
        }
    }
    if s.range.is_none() {
        if !(lo <= hi) {
            return Err(RenderError::NoRange(field.name.clone()).into());
        }
        s.range = Some((lo, hi));
    }
    if s.unit_distance.is_none() {
        let d = (0..3).map(|k| (max[k] - min[k]).powi(2)).sum::<f64>().sqrt();
        s.unit_distance = Some(d / 100.0);
    }
    Ok(s)
}

/// The rank that composites pixel `(x, y)` of a frame `width` wide among `ranks`.
pub fn tile_owner(x: u32, y: u32, width: u32, ranks: usize) -> usize {
    let tiles_across = width.div_ceil(TILE) as usize;
    ((y / TILE) as usize * tiles_across + (x / TILE) as usize) % ranks
}

/// Renders one frame from every rank's `scene` (its own cells); every rank calls it with the same
/// settings. Returns the image on rank 0 (`None` elsewhere) and this rank's figures. Equal to the
/// single-process render of the whole mesh up to the rounding of the re-associated compositing sums.
pub fn render<C: Communicator>(
    comm: &C,
    scene: &Scene,
    settings: &RenderSettings,
) -> Result<(Option<Image>, RankStats), DistError> {
    let options = &settings.options;
    if !supported(options.integrator) {
        return Err(DistError::Integrator(options.integrator));
    }
    if options.early_termination.is_some() {
        return Err(DistError::Unsupported("early termination"));
    }
    if options.needs_point_gradients() {
        return Err(DistError::Unsupported(
            "smooth normals (a point's normal needs the cells of other ranks around it): use flat normals",
        ));
    }
    let settings = resolve(comm, scene, settings)?;
    let (ranks, rank) = (comm.size(), comm.rank());
    let mut stats = RankStats { rank, ..Default::default() };
    let start = Instant::now();
    let fragments = render_fragments(scene, &settings)?;
    stats.render = start.elapsed();
    stats.fragments = fragments.fragments.len();
    stats.cell_steps = fragments.cell_steps;
    stats.failed_rays = fragments.failed_rays;

    // Pack: for each tile owner, (pixel, count, fragments...) of the pixels it owns that have any.
    let start = Instant::now();
    let (w, h) = (settings.size.width, settings.size.height);
    let mut send = vec![Vec::new(); ranks];
    for y in 0..h {
        for x in 0..w {
            let p = (y * w + x) as usize;
            let mine = fragments.of_pixel(p);
            if mine.is_empty() {
                continue;
            }
            let out = &mut send[tile_owner(x, y, w, ranks)];
            out.extend_from_slice(&(p as u32).to_le_bytes());
            out.extend_from_slice(&(mine.len() as u32).to_le_bytes());
            for f in mine {
                f.write(out);
            }
        }
    }
    drop(fragments);
    stats.bytes_sent = send.iter().enumerate().filter(|(r, _)| *r != rank).map(|(_, b)| b.len()).sum();
    stats.pack = start.elapsed();

    let start = Instant::now();
    let received = comm.all_to_all(send);
    stats.exchange = start.elapsed();

    // Composite the pixels of this rank's tiles.
    let start = Instant::now();
    let mut by_pixel: std::collections::BTreeMap<u32, Vec<Fragment>> = Default::default();
    for (from, bytes) in received.iter().enumerate() {
        let mut at = 0;
        while at < bytes.len() {
            let bad = |what: String| DistError::Protocol { rank, what: format!("from rank {from}, byte {at}: {what}") };
            let header = bytes.get(at..at + 8).ok_or_else(|| bad("a cut-off pixel header".into()))?;
            let p = u32::from_le_bytes(header[..4].try_into().expect("4 bytes"));
            let n = u32::from_le_bytes(header[4..].try_into().expect("4 bytes")) as usize;
            if p >= w * h {
                return Err(bad(format!("pixel {p} is outside the {w}x{h} image")));
            }
            let body = bytes
                .get(at + 8..at + 8 + n * FRAGMENT_BYTES)
                .ok_or_else(|| bad(format!("{n} fragments do not fit in the {} bytes left", bytes.len() - at - 8)))?;
            by_pixel.entry(p).or_default().extend(body.chunks_exact(FRAGMENT_BYTES).map(Fragment::read));
            at += 8 + n * FRAGMENT_BYTES;
        }
    }
    let mip = settings.options.integrator == IntegratorKind::Mip;
    let (_, mapping) = scene.mapping(&settings)?;
    let integrator = AnyIntegrator::new(settings.options.integrator, Shading { transfer: &settings.transfer, mapping });
    let mut done = Vec::with_capacity(by_pixel.len() * 20);
    for (p, mut frags) in by_pixel {
        stats.fragments_per_pixel[frags.len().min(7)] += 1;
        let light = composite(&mut frags, mip);
        let rgba = if mip {
            let mut max = PixelLight::default();
            max.max_scalar = light[0];
            integrator.finish(&max)
        } else {
            light
        };
        done.extend_from_slice(&p.to_le_bytes());
        for c in rgba {
            done.extend_from_slice(&(c as f32).to_le_bytes());
        }
    }
    stats.composite = start.elapsed();

    let start = Instant::now();
    let gathered = comm.gather(done);
    let image = match gathered {
        None => None,
        Some(parts) => {
            let mut image = Image::try_new(w, h).map_err(RenderError::from)?;
            for (from, bytes) in parts.iter().enumerate() {
                if bytes.len() % 20 != 0 {
                    return Err(DistError::Protocol {
                        rank,
                        what: format!("rank {from} sent {} bytes of pixels", bytes.len()),
                    });
                }
                for chunk in bytes.chunks_exact(20) {
                    let p = u32::from_le_bytes(chunk[..4].try_into().expect("4 bytes")) as usize;
                    let c = |k: usize| f32::from_le_bytes(chunk[4 + 4 * k..8 + 4 * k].try_into().expect("4 bytes"));
                    let pixel = image.pixels.get_mut(p).ok_or_else(|| DistError::Protocol {
                        rank,
                        what: format!("rank {from} sent pixel {p}, outside the image"),
                    })?;
                    *pixel = [c(0), c(1), c(2), c(3)];
                }
            }
            Some(image)
        }
    };
    stats.gather = start.elapsed();
    Ok((image, stats))
}

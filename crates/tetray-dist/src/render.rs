//! One image from many ranks: each renders the fragments of its own cells, the fragments travel to the
//! rank that owns their pixel's tile (direct send: tiles dealt out in turn, so that every rank gets a
//! share of the busy and the empty parts of the image), each tile owner sorts and composites its
//! pixels, and rank 0 gathers the finished tiles.
//!
//! ## Beyond a few hundred ranks: radix-k ([`Compositor::RadixK`])
//! Direct send costs each rank a message to every other (N² messages a frame), and the tiles each rank
//! owns shrink as N grows. Radix-k (Peterka et al. 2009) factors N = k₁ k₂ … ([`radix_k_rounds`]) and
//! composites in rounds: in round i, groups of kᵢ ranks split the image region they share into kᵢ parts
//! and each receives the fragments of its part from the others of its group. Fragments cannot simply be
//! composited inside a group, since a run of another group's rank may lie between two of them in depth;
//! but two runs that abut (one's end is the other's start: the ray crossed from one rank into the other,
//! a distance both ranks place bit for bit alike, see `tetray::walk::canonical_crossing`) compose exactly
//! into one. So each round merges the sorted lists and coalesces abutting neighbours, a pixel's list
//! shrinks as the ranks holding its neighbouring runs meet, and the last round's owner composites what is
//! left. Messages per rank fall from N - 1 to Σ (kᵢ - 1). The region split is an order of the pixels
//! that spreads each part over the whole image (load balance), and each round is one all-to-all of the
//! [`Communicator`] with empty messages outside the group (over MPI, sub-communicators per group would
//! make each round cost its group only; `examples/traffic.rs` measures the fragments per pixel that set
//! the volume).

use crate::comm::Communicator;
use crate::fragment::{composite, render_fragments_with, supported, Fragment, FRAGMENT_BYTES};
use std::time::{Duration, Instant};
use tetray::gradients::PointGradients;
use tetray::image::Image;
use tetray::integrate::{AnyIntegrator, Integrator, IntegratorKind, PixelLight, Shading};
use tetray::topology::FACE_VERTICES;
use tetray::walk::Scalars;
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

/// How the ranks bring each pixel's fragments together.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Compositor {
    /// Every rank sends each tile owner the fragments of its tiles, in one exchange (N - 1 messages a
    /// rank): the simplest, and the fastest for tens of ranks.
    #[default]
    DirectSend,
    /// Radix-k rounds (Peterka et al. 2009; see the module documentation): groups of at most `radix`
    /// ranks split the part of the image they share, abutting runs are merged as the ranks that hold them
    /// meet, and each rank ends with 1/N of the image (Σ (kᵢ - 1) messages a rank).
    RadixK { radix: usize },
}

/// Renders one frame from every rank's `scene` (its own cells) by direct send ([`render_with`]).
pub fn render<C: Communicator>(
    comm: &C,
    scene: &Scene,
    settings: &RenderSettings,
) -> Result<(Option<Image>, RankStats), DistError> {
    render_with(comm, scene, settings, Compositor::DirectSend)
}

/// Renders one frame from every rank's `scene` (its own cells); every rank calls it with the same
/// settings and compositor. Returns the image on rank 0 (`None` elsewhere) and this rank's figures.
/// Equal to the single-process render of the whole mesh up to the rounding of the re-associated
/// compositing sums.
pub fn render_with<C: Communicator>(
    comm: &C,
    scene: &Scene,
    settings: &RenderSettings,
    compositor: Compositor,
) -> Result<(Option<Image>, RankStats), DistError> {
    let options = &settings.options;
    if !supported(options.integrator) {
        return Err(DistError::Integrator(options.integrator));
    }
    if options.early_termination.is_some() {
        return Err(DistError::Unsupported("early termination"));
    }
    let settings = resolve(comm, scene, settings)?;
    let rank = comm.rank();
    let mut stats = RankStats { rank, ..Default::default() };
    let start = Instant::now();
    let gradients = match options.needs_point_gradients() {
        true => point_gradients(comm, scene, &settings, &mut stats)?,
        false => None,
    };
    let fragments = render_fragments_with(scene, &settings, gradients.as_ref())?;
    stats.render = start.elapsed();
    stats.fragments = fragments.fragments.len();
    stats.cell_steps = fragments.cell_steps;
    stats.failed_rays = fragments.failed_rays;

    let (w, h) = (settings.size.width, settings.size.height);
    let mine = match compositor {
        Compositor::DirectSend => direct_send(comm, &fragments, w, h, &mut stats)?,
        Compositor::RadixK { radix } => {
            radix_k(comm, &fragments, w, h, radix, settings.options.integrator, &mut stats)?
        }
    };
    drop(fragments);

    // Composite the pixels this rank ended with.
    let start = Instant::now();
    let mip = settings.options.integrator == IntegratorKind::Mip;
    let (_, mapping) = scene.mapping(&settings)?;
    let integrator = AnyIntegrator::new(settings.options.integrator, Shading { transfer: &settings.transfer, mapping });
    let mut done = Vec::with_capacity(mine.len() * 20);
    for (p, mut frags) in mine {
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

/// The point gradients of the rendered field for smooth normals, as the whole mesh has them: each rank
/// sums its own cells around each point ([`PointGradients::sums`]), and the sums at the points on its
/// boundary (where other ranks' cells may meet it) are shared with every rank, matched by their
/// coordinates, bit for bit, and added. `None` for cell data (no gradient inside a cell).
fn point_gradients<C: Communicator>(
    comm: &C,
    scene: &Scene,
    settings: &RenderSettings,
    stats: &mut RankStats,
) -> Result<Option<PointGradients>, DistError> {
    let (scalars, _) = scene.mapping(settings)?;
    let Scalars::Point(values) = scalars else { return Ok(None) };
    let mesh = &scene.mesh;
    let mut sums = PointGradients::sums(mesh, values);
    let mut on_boundary = vec![false; mesh.points().len()];
    for bf in scene.topology.boundary_faces() {
        let tet = mesh.tets()[bf.cell as usize];
        for l in FACE_VERTICES[bf.face as usize] {
            on_boundary[tet[l] as usize] = true;
        }
    }
    let key = |p: [f64; 3]| p.map(f64::to_bits);
    let mut mine = Vec::new();
    for (v, _) in on_boundary.iter().enumerate().filter(|(_, &b)| b) {
        for x in mesh.points()[v].iter().chain(&sums[v]) {
            mine.extend_from_slice(&x.to_le_bytes());
        }
    }
    stats.bytes_sent += mine.len() * comm.size().saturating_sub(1);
    let start = Instant::now();
    let all = comm.all_gather(mine);
    stats.exchange += start.elapsed();
    let index: std::collections::HashMap<[u64; 3], usize> =
        on_boundary.iter().enumerate().filter(|(_, &b)| b).map(|(v, _)| (key(mesh.points()[v]), v)).collect();
    const RECORD: usize = 7 * 8;
    for (from, bytes) in all.iter().enumerate() {
        if from == comm.rank() {
            continue;
        }
        if bytes.len() % RECORD != 0 {
            let what = format!("rank {from} sent {} bytes of point gradients", bytes.len());
            return Err(DistError::Protocol { rank: comm.rank(), what });
        }
        for record in bytes.chunks_exact(RECORD) {
            let x = |k: usize| f64::from_le_bytes(record[8 * k..8 * k + 8].try_into().expect("8 bytes"));
            if let Some(&v) = index.get(&key([x(0), x(1), x(2)])) {
                for k in 0..4 {
                    sums[v][k] += x(3 + k);
                }
            }
        }
    }
    Ok(Some(PointGradients::from_sums(&sums)))
}

/// Fragments of pixels, keyed by pixel (row-major index), each list in no particular order.
type PixelLists = std::collections::BTreeMap<u32, Vec<Fragment>>;

/// Appends pixel `p`'s fragments to a message: the pixel, their count, the fragments.
fn pack_pixel(out: &mut Vec<u8>, p: u32, fragments: &[Fragment]) {
    out.extend_from_slice(&p.to_le_bytes());
    out.extend_from_slice(&(fragments.len() as u32).to_le_bytes());
    for f in fragments {
        f.write(out);
    }
}

/// The pixel lists of the messages `received` (one per rank), added to `into`; a message that does
/// not parse, or names a pixel outside the `pixels` of the image, is a protocol error.
fn unpack_into(received: &[Vec<u8>], pixels: u32, rank: usize, into: &mut PixelLists) -> Result<(), DistError> {
    for (from, bytes) in received.iter().enumerate() {
        let mut at = 0;
        while at < bytes.len() {
            let bad = |what: String| DistError::Protocol { rank, what: format!("from rank {from}, byte {at}: {what}") };
            let header = bytes.get(at..at + 8).ok_or_else(|| bad("a cut-off pixel header".into()))?;
            let p = u32::from_le_bytes(header[..4].try_into().expect("4 bytes"));
            let n = u32::from_le_bytes(header[4..].try_into().expect("4 bytes")) as usize;
            if p >= pixels {
                return Err(bad(format!("pixel {p} is outside the image of {pixels} pixels")));
            }
            let body = bytes
                .get(at + 8..at + 8 + n * FRAGMENT_BYTES)
                .ok_or_else(|| bad(format!("{n} fragments do not fit in the {} bytes left", bytes.len() - at - 8)))?;
            into.entry(p).or_default().extend(body.chunks_exact(FRAGMENT_BYTES).map(Fragment::read));
            at += 8 + n * FRAGMENT_BYTES;
        }
    }
    Ok(())
}

/// One all-to-all of `send`, timed and counted into `stats`; what each rank sent this one.
fn exchange<C: Communicator>(comm: &C, send: Vec<Vec<u8>>, stats: &mut RankStats) -> Vec<Vec<u8>> {
    stats.bytes_sent += send.iter().enumerate().filter(|(r, _)| *r != comm.rank()).map(|(_, b)| b.len()).sum::<usize>();
    let start = Instant::now();
    let received = comm.all_to_all(send);
    stats.exchange += start.elapsed();
    received
}

/// Direct send: every pixel's fragments to the owner of its tile, in one exchange; the lists of this
/// rank's tiles.
fn direct_send<C: Communicator>(
    comm: &C,
    fragments: &crate::fragment::Fragments,
    w: u32,
    h: u32,
    stats: &mut RankStats,
) -> Result<PixelLists, DistError> {
    let start = Instant::now();
    let mut send = vec![Vec::new(); comm.size()];
    for y in 0..h {
        for x in 0..w {
            let p = y * w + x;
            let mine = fragments.of_pixel(p as usize);
            if !mine.is_empty() {
                pack_pixel(&mut send[tile_owner(x, y, w, comm.size())], p, mine);
            }
        }
    }
    stats.pack += start.elapsed();
    let received = exchange(comm, send, stats);
    let start = Instant::now();
    let mut lists = PixelLists::new();
    unpack_into(&received, w * h, comm.rank(), &mut lists)?;
    stats.composite += start.elapsed();
    Ok(lists)
}

/// The rounds of radix-k for `ranks`: group sizes of at most `radix` (a prime factor larger than it is a
/// round of its own), whose product is `ranks`.
pub fn radix_k_rounds(ranks: usize, radix: usize) -> Vec<usize> {
    let radix = radix.max(2);
    let mut primes = Vec::new();
    let (mut n, mut p) = (ranks.max(1), 2);
    while n > 1 {
        while n % p == 0 {
            primes.push(p);
            n /= p;
        }
        p += 1;
    }
    // Largest first, each round filled up to the radix.
    primes.reverse();
    let mut rounds: Vec<usize> = Vec::new();
    for p in primes {
        match rounds.iter_mut().find(|k| **k * p <= radix) {
            Some(k) => *k *= p,
            None => rounds.push(p),
        }
    }
    rounds
}

/// Where pixel `p` stands in the order that radix-k splits (`p · s mod P` for an `s` coprime to the
/// `P` pixels): contiguous runs of positions are pixels spread over the whole image, so every rank's
/// share has busy and empty pixels alike.
struct PixelOrder {
    pixels: u64,
    stride: u64,
}

impl PixelOrder {
    fn new(pixels: u32) -> PixelOrder {
        let pixels = u64::from(pixels.max(1));
        let gcd = |mut a: u64, mut b: u64| {
            while b != 0 {
                (a, b) = (b, a % b);
            }
            a
        };
        // About the golden ratio of the pixels, nudged until coprime.
        let mut stride = ((pixels as f64 * 0.618_034) as u64).max(1);
        while gcd(stride, pixels) != 1 {
            stride += 1;
        }
        PixelOrder { pixels, stride }
    }

    fn position(&self, p: u32) -> u64 {
        u64::from(p) * self.stride % self.pixels
    }
}

/// Radix-k: in round i the ranks that differ only in digit i (of the mixed-radix number the rounds make of
/// a rank) split the positions they share into kᵢ parts, each taking one part's fragments from the others.
/// After each round a pixel's list is sorted and runs that abut (one's end is the next one's start, bit
/// for bit: the walk places boundary crossings canonically) are composited into one, which is exact
/// since nothing can lie between them; for MIP every list becomes its maximum. The lists of this rank's
/// final share.
fn radix_k<C: Communicator>(
    comm: &C,
    fragments: &crate::fragment::Fragments,
    w: u32,
    h: u32,
    radix: usize,
    integrator: IntegratorKind,
    stats: &mut RankStats,
) -> Result<PixelLists, DistError> {
    let (ranks, rank) = (comm.size(), comm.rank());
    let order = PixelOrder::new(w * h);
    let mut lists = PixelLists::new();
    for p in 0..w * h {
        let mine = fragments.of_pixel(p as usize);
        if !mine.is_empty() {
            lists.insert(p, mine.to_vec());
        }
    }
    let (mut lo, mut hi) = (0u64, order.pixels);
    let mut stride = 1;
    for k in radix_k_rounds(ranks, radix) {
        let start = Instant::now();
        let digit = (rank / stride) % k;
        let bound = |j: usize| lo + (hi - lo) * j as u64 / k as u64;
        let part = |p: u32| {
            let at = order.position(p);
            (0..k).find(|&j| at < bound(j + 1)).unwrap_or(k - 1)
        };
        let mut send = vec![Vec::new(); ranks];
        let mut kept = PixelLists::new();
        for (p, list) in std::mem::take(&mut lists) {
            let j = part(p);
            if j == digit {
                kept.insert(p, list);
            } else {
                pack_pixel(&mut send[rank - digit * stride + j * stride], p, &list);
            }
        }
        stats.pack += start.elapsed();
        let received = exchange(comm, send, stats);
        let start = Instant::now();
        unpack_into(&received, w * h, rank, &mut kept)?;
        for list in kept.values_mut() {
            coalesce(list, integrator == IntegratorKind::Mip);
        }
        lists = kept;
        (lo, hi) = (bound(digit), bound(digit + 1));
        stride *= k;
        stats.composite += start.elapsed();
    }
    Ok(lists)
}

/// A pixel's fragments sorted by where they start, with abutting neighbours composited into one (front
/// to back, as [`composite`] does); for MIP, the one fragment of their maximum.
fn coalesce(list: &mut Vec<Fragment>, mip: bool) {
    if mip {
        let max = list.iter().map(|f| f.rgba[0]).fold(f64::NEG_INFINITY, f64::max);
        let (t_in, t_out) = (
            list.iter().map(|f| f.t_in).fold(f64::INFINITY, f64::min),
            list.iter().map(|f| f.t_out).fold(f64::NEG_INFINITY, f64::max),
        );
        list.clear();
        list.push(Fragment { t_in, t_out, rgba: [max, 0.0, 0.0, 0.0] });
        return;
    }
    list.sort_by(|a, b| a.t_in.total_cmp(&b.t_in).then(a.t_out.total_cmp(&b.t_out)));
    let mut merged: Vec<Fragment> = Vec::with_capacity(list.len());
    for f in list.drain(..) {
        match merged.last_mut() {
            Some(front) if front.t_out.to_bits() == f.t_in.to_bits() => {
                let t = 1.0 - front.rgba[3];
                for k in 0..3 {
                    front.rgba[k] += t * f.rgba[k];
                }
                front.rgba[3] = 1.0 - t * (1.0 - f.rgba[3]);
                front.t_out = f.t_out;
            }
            _ => merged.push(f),
        }
    }
    *list = merged;
}

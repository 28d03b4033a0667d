//! Cluster rendering over MPI (rsmpi on OpenMPI, feature `mpi`): a backend
//! that farms image regions out to the ranks of `mpirun`, each rendering
//! with its own backend (CPU threads or its own GPU), and assembles the
//! image on rank 0. The paper's section 3.2: `static` (equal contiguous row
//! bands, gathered with `MPI_Gatherv`), `static-interleaved` (blocks of 8
//! rows dealt round-robin) and `dynamic` (rank 0 the master hands out tiles on demand
//! and renders nothing). No MPI type leaves this module.
//!
//! Every rank runs the same command (SPMD) and calls [`Cluster::render`]
//! with the same arguments; rank 0's frame holds the image, the others'
//! frames are empty. An error on any rank must end the whole job: the
//! caller reports it and calls [`Mpi::abort`].

use crate::image::Image;
use crate::render::{Backend, Frame, Normalise, Region, RenderError, RenderParams, SlabPlacement, Stats};
use crate::tf::{self, TfError, TransferFunction};
use crate::volume::{DType, Scaling, Volume, Voxels};
use mpi::datatype::PartitionMut;
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// How the image is shared out.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// P equal contiguous row bands, one per rank (the paper's static).
    Static,
    /// Blocks of [`INTERLEAVE`] rows dealt round-robin: block b to rank
    /// b mod P.
    StaticInterleaved,
    /// Rank 0 hands out `tile × tile` tiles to whichever worker is idle
    /// (the paper's dynamic; the master renders nothing when P > 1).
    Dynamic,
    /// Sort-last: the volume cut along the view's principal axis into P
    /// slabs of whole cells; each rank holds and renders only its slab
    /// (plus the planes its gradients need), and rank 0 composites the
    /// partial images front to back with the exact over operator.
    Slabs,
}

impl std::str::FromStr for Mode {
    type Err = String;
    fn from_str(s: &str) -> Result<Mode, String> {
        match s {
            "static" => Ok(Mode::Static),
            "static-interleaved" => Ok(Mode::StaticInterleaved),
            "dynamic" => Ok(Mode::Dynamic),
            "slabs" => Ok(Mode::Slabs),
            other => Err(format!("unknown --cluster mode '{other}': use static, static-interleaved, dynamic or slabs")),
        }
    }
}

impl Mode {
    /// The name `--cluster` takes.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Static => "static",
            Mode::StaticInterleaved => "static-interleaved",
            Mode::Dynamic => "dynamic",
            Mode::Slabs => "slabs",
        }
    }
}

/// One rank's share of the last frame.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RankReport {
    /// The rank.
    pub rank: usize,
    /// Seconds in its backend's renders.
    pub render_s: f64,
    /// Regions (bands, rows or tiles) it rendered.
    pub tiles: usize,
    /// Seconds it waited for other ranks (in receives and the gather).
    pub idle_s: f64,
    /// Seconds in communication calls, waiting included.
    pub comm_s: f64,
    /// Bytes it sent.
    pub bytes_sent: u64,
    /// Its GPU stages over its regions, `(stage, count, total seconds)`, in
    /// order of first appearance (empty on the CPU).
    pub gpu: Vec<(String, usize, f64)>,
}

/// Seconds a rank may wait for its peers before the watchdog ends the job.
pub const DEFAULT_TIMEOUT_S: u64 = 30;

/// The MPI environment of this process: initialised once, finalised when
/// dropped. A watchdog thread ends the whole job when a rank has waited
/// longer than the timeout (`OCRAY_CLUSTER_TIMEOUT`, seconds) for its peers.
pub struct Mpi {
    waiting_since: Arc<AtomicU64>,
    done: Arc<AtomicBool>,
    start: Instant,
    // Last: finalises MPI after everything else is gone.
    _universe: mpi::environment::Universe,
}

impl Mpi {
    /// Initialises MPI (thread support `multiple`: the watchdog may abort
    /// from its own thread); `None` where MPI cannot start.
    pub fn init() -> Option<Mpi> {
        let (universe, _) = mpi::initialize_with_threading(mpi::Threading::Multiple)?;
        let world = universe.world();
        let timeout = std::env::var("OCRAY_CLUSTER_TIMEOUT")
            .ok()
            .and_then(|v| v.parse::<u64>().ok())
            .filter(|&t| t > 0)
            .unwrap_or(DEFAULT_TIMEOUT_S);
        let waiting_since = Arc::new(AtomicU64::new(0));
        let done = Arc::new(AtomicBool::new(false));
        let start = Instant::now();
        let (w, d, rank) = (waiting_since.clone(), done.clone(), world.rank());
        std::thread::spawn(move || loop {
            std::thread::sleep(Duration::from_millis(200));
            if d.load(Ordering::Relaxed) {
                return;
            }
            let since = w.load(Ordering::Relaxed);
            let now = start.elapsed().as_millis() as u64 + 1;
            // Rank 0 speaks first where several ranks wait alike.
            let grace = if rank == 0 { 0 } else { 1000 };
            if since != 0 && now.saturating_sub(since) > timeout * 1000 + grace {
                // The one line the job ends with; the library prints
                // nothing else.
                use std::io::Write as _;
                let _ = writeln!(
                    std::io::stderr(),
                    "ocray: error: rank {rank}: no progress for {timeout} s (a peer is stuck or gone): aborting the job"
                );
                SimpleCommunicator::world().abort(1);
            }
        });
        Some(Mpi { waiting_since, done, start, _universe: universe })
    }

    /// `MPI_COMM_WORLD` (a handle made on demand: MPI handles are not
    /// `Send`, and backends are).
    fn world(&self) -> SimpleCommunicator {
        SimpleCommunicator::world()
    }

    /// This process's rank.
    pub fn rank(&self) -> usize {
        self.world().rank() as usize
    }

    /// The number of ranks.
    pub fn size(&self) -> usize {
        self.world().size() as usize
    }

    /// The rank among those on this node (`OMPI_COMM_WORLD_LOCAL_RANK`),
    /// for picking a GPU per rank; 0 where unknown.
    pub fn local_rank(&self) -> usize {
        std::env::var("OMPI_COMM_WORLD_LOCAL_RANK").ok().and_then(|v| v.parse().ok()).unwrap_or(0)
    }

    /// The dims and spacing of the volume rank 0 loaded (rank 0 passes
    /// `Some`), on every rank: for the slabs of `--broadcast-volume` to
    /// choose the view's principal axis before the slabs are sent.
    pub fn broadcast_lattice(&self, vol: Option<&Volume>) -> ([usize; 3], [f64; 3]) {
        let mut head = vol.map(header_of).unwrap_or([0f64; 10]);
        let t = self.wait_begin();
        self.world().process_at_rank(0).broadcast_into(&mut head[..]);
        self.wait_end(t);
        ([head[0] as usize, head[1] as usize, head[2] as usize], [head[3], head[4], head[5]])
    }

    /// The volume rank 0 loaded, on every rank (`--broadcast-volume`):
    /// rank 0 passes `Some`, the others `None`. Its layout, spacing and
    /// scaling go first, then the stored bytes in pieces of at most 1 GiB
    /// (MPI counts are 32-bit).
    pub fn broadcast_volume(&self, vol: Option<Volume>) -> Result<Volume, RenderError> {
        let world = self.world();
        let root = world.process_at_rank(0);
        let mut head = vol.as_ref().map(header_of).unwrap_or([0f64; 10]);
        let t = self.wait_begin();
        root.broadcast_into(&mut head[..]);
        let n = header_bytes(&head);
        let mut bytes = match &vol {
            Some(v) => v.voxels().to_le_bytes(),
            None => {
                crate::input::check_memory(n as u64, "the broadcast volume").map_err(RenderError::Params)?;
                vec![0u8; n]
            }
        };
        for piece in bytes.chunks_mut(1 << 30) {
            root.broadcast_into(piece);
        }
        self.wait_end(t);
        match vol {
            Some(v) => Ok(v),
            None => volume_of(&head, bytes),
        }
    }

    /// Slabs sent by rank 0 (`--cluster slabs --broadcast-volume`): rank 0
    /// passes the whole volume and keeps its own slab; every other rank
    /// receives only its slab (planes along `axis`, see [`slab_of`]).
    /// Returns the slab and the whole volume's dims.
    pub fn scatter_slabs(&self, vol: Option<Volume>, axis: usize) -> Result<(Volume, [usize; 3]), RenderError> {
        let world = self.world();
        let (rank, size) = (self.rank(), self.size());
        let mut dims = vol.as_ref().map(|v| v.dims().map(|d| d as u64)).unwrap_or([0; 3]);
        let t = self.wait_begin();
        world.process_at_rank(0).broadcast_into(&mut dims[..]);
        let full = dims.map(|d| d as usize);
        let crop = |v: &Volume, r: usize| {
            let s = slab_of(full[axis], r, size);
            v.crop(axis, s.planes.0, s.planes.1).map_err(|e| RenderError::Cluster(format!("slab {r}: {e}")))
        };
        let slab = if let Some(v) = vol {
            for r in 1..size {
                let sub = crop(&v, r)?;
                let dest = world.process_at_rank(r as i32);
                dest.send_with_tag(&header_of(&sub)[..], TAG_SLAB);
                for piece in sub.voxels().to_le_bytes().chunks(1 << 30) {
                    dest.send_with_tag(piece, TAG_SLAB);
                }
            }
            crop(&v, 0)?
        } else {
            let src = world.process_at_rank(0);
            let (head, _) = src.receive_vec_with_tag::<f64>(TAG_SLAB);
            let head: [f64; 10] =
                head.try_into().map_err(|_| RenderError::Cluster(format!("rank {rank}: a bad slab header")))?;
            let n = header_bytes(&head);
            crate::input::check_memory(n as u64, "the slab").map_err(RenderError::Params)?;
            let mut bytes = Vec::with_capacity(n);
            while bytes.len() < n {
                let (piece, _) = src.receive_vec_with_tag::<u8>(TAG_SLAB);
                bytes.extend_from_slice(&piece);
            }
            volume_of(&head, bytes)?
        };
        self.wait_end(t);
        Ok((slab, full))
    }

    /// The smallest `lo` and the largest `hi` over every rank.
    pub fn all_min_max(&self, lo: f64, hi: f64) -> (f64, f64) {
        let world = self.world();
        let (mut a, mut b) = (0f64, 0f64);
        world.all_reduce_into(&lo, &mut a, mpi::collective::SystemOperation::min());
        world.all_reduce_into(&hi, &mut b, mpi::collective::SystemOperation::max());
        (a, b)
    }

    /// The `auto` TF of the whole volume, from this rank's slab `vol` of a
    /// lattice of `dims` cut along `axis` (see [`slab_of`]): each rank
    /// counts the histogram of its own planes, the counts are summed over
    /// the ranks, and every rank chooses from the sum, as one process would
    /// from the whole volume. Every rank must call it.
    pub fn slabs_auto_tf(
        &self,
        vol: &Volume,
        norm: &Normalise,
        axis: usize,
        dims: [usize; 3],
    ) -> Result<TransferFunction, TfError> {
        let slab = slab_of(dims[axis], self.rank(), self.size());
        let own = slab.owned.0 - slab.planes.0..slab.owned.1 - slab.planes.0;
        let mine = crate::render::normalised_histogram(vol, norm, Some((axis, own)));
        let mut sum = [0u64; tf::AUTO_BINS];
        let t = self.wait_begin();
        self.world().all_reduce_into(&mine[..], &mut sum[..], mpi::collective::SystemOperation::sum());
        self.wait_end(t);
        tf::auto_tf_of(&sum, dims)
    }

    /// Ends every rank of the job with exit code `code`.
    pub fn abort(&self, code: i32) -> ! {
        self.world().abort(code)
    }

    /// Marks the start of a wait for peers (armed watchdog).
    fn wait_begin(&self) -> Instant {
        self.waiting_since.store(self.start.elapsed().as_millis() as u64 + 1, Ordering::Relaxed);
        Instant::now()
    }

    /// Marks its end; returns the seconds waited.
    fn wait_end(&self, t: Instant) -> f64 {
        self.waiting_since.store(0, Ordering::Relaxed);
        t.elapsed().as_secs_f64()
    }
}

impl Drop for Mpi {
    fn drop(&mut self) {
        self.done.store(true, Ordering::Relaxed);
    }
}

/// One rank's slab along the principal axis, in lattice planes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Slab {
    /// Its cells lie between planes `cells.0` and `cells.1` (`cells.0 ==
    /// cells.1`: no cell, when there are more ranks than cells).
    pub cells: (usize, usize),
    /// The planes it must hold: its own and the one on each side that its
    /// gradients read, within the lattice.
    pub planes: (usize, usize),
    /// The planes `owned.0..owned.1` it counts as its own for the whole
    /// volume's statistics: neighbouring slabs share a plane (and hold
    /// each other's as ghosts), and each plane belongs to one rank alone.
    pub owned: (usize, usize),
}

/// Rank `r`'s slab of `p` along an axis of `len` lattice planes: the cells
/// shared out as evenly as whole cells allow.
pub fn slab_of(len: usize, r: usize, p: usize) -> Slab {
    let cells = len.saturating_sub(1);
    let (c0, c1) = (cells * r / p, cells * (r + 1) / p);
    // A slab owns its cells' front planes; the last rank the last plane too.
    let owned = (c0, if r + 1 == p { len } else { c1 });
    Slab { cells: (c0, c1), planes: (c0.saturating_sub(1), (c1 + 1).min(len.saturating_sub(1))), owned }
}

/// A volume's layout, spacing, type and scaling as ten numbers.
fn header_of(v: &Volume) -> [f64; 10] {
    let (d, s) = (v.dims(), v.spacing());
    let code = DTYPES.iter().position(|t| *t == v.dtype()).unwrap_or(0);
    let sc = v.scaling();
    [
        d[0] as f64,
        d[1] as f64,
        d[2] as f64,
        s[0],
        s[1],
        s[2],
        code as f64,
        sc.is_some() as u8 as f64,
        sc.map(|x| f64::from(x.slope)).unwrap_or(1.0),
        sc.map(|x| f64::from(x.inter)).unwrap_or(0.0),
    ]
}

/// The stored types by [`header_of`]'s code.
const DTYPES: [DType; 4] = [DType::U8, DType::U16, DType::I16, DType::F32];

/// Bytes of the voxels a header describes.
fn header_bytes(head: &[f64; 10]) -> usize {
    let dtype = DTYPES[(head[6] as usize).min(3)];
    (head[0] as usize) * (head[1] as usize) * (head[2] as usize) * dtype.size()
}

/// The volume of a header and its bytes.
fn volume_of(head: &[f64; 10], bytes: Vec<u8>) -> Result<Volume, RenderError> {
    let dims = [head[0] as usize, head[1] as usize, head[2] as usize];
    let dtype = DTYPES[(head[6] as usize).min(3)];
    let voxels = Voxels::from_le_bytes(dtype, &bytes)
        .ok_or_else(|| RenderError::Cluster("the sent volume's bytes do not match its type".into()))?;
    drop(bytes);
    let scaling = (head[7] != 0.0).then_some(Scaling { slope: head[8] as f32, inter: head[9] as f32 });
    Volume::new(dims, [head[3], head[4], head[5]], voxels)
        .and_then(|v| v.try_with_scaling(scaling))
        .map_err(|e| RenderError::Cluster(format!("the sent volume: {e}")))
}

/// The views `slabs` renders.
pub const SLABS_VIEWS: &str =
    "--cluster slabs renders axis views (--view ±x|±y|±z) and cameras (--view-dir, --azimuth/--elevation) only";

/// Rows per block of `static-interleaved`.
pub const INTERLEAVE: usize = 8;

/// Tags of the dynamic mode's messages.
const TAG_TILE: i32 = 1;
const TAG_PIXELS: i32 = 2;
const TAG_SLAB: i32 = 3;
const TAG_BLOCK: i32 = 4;

/// The cluster backend: the ranks' backends behind one [`Backend`].
pub struct Cluster {
    mpi: Mpi,
    mode: Mode,
    tile: usize,
    inner: Box<dyn Backend>,
    reports: Vec<RankReport>,
    /// Slabs: the whole lattice's dims.
    lattice: Option<[usize; 3]>,
}

/// A slab rank's part of a frame.
struct SlabPart {
    /// The parameters it renders its slab with: its cells (and, on an
    /// oblique view, where its slab lies in the whole lattice).
    params: RenderParams,
    /// False when it has no cell (more ranks than cells).
    has_cells: bool,
    /// True when the viewer looks along `+a`: rank 0's slab is in front.
    positive: bool,
}

impl Cluster {
    /// A cluster backend over `mpi`, each rank rendering with `inner`;
    /// `tile` (at least 1) is the dynamic mode's tile side in pixels.
    pub fn new(mpi: Mpi, mode: Mode, tile: usize, inner: Box<dyn Backend>) -> Cluster {
        Cluster { mpi, mode, tile: tile.max(1), inner, reports: vec![], lattice: None }
    }

    /// For `slabs`: the volume each rank renders is its slab (see
    /// [`slab_of`], along the view's principal axis) of a lattice of `dims`.
    pub fn set_lattice(&mut self, dims: [usize; 3]) {
        self.lattice = Some(dims);
    }

    /// This rank's slab of a lattice of `len` planes.
    pub fn slab(&self, len: usize) -> Slab {
        slab_of(len, self.mpi.rank(), self.mpi.size())
    }

    /// The MPI environment (rank, size, abort).
    pub fn mpi(&self) -> &Mpi {
        &self.mpi
    }

    /// The mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// The dynamic mode's tile side.
    pub fn tile(&self) -> usize {
        self.tile
    }

    /// Every rank's share of the last frame (on rank 0; empty elsewhere).
    pub fn reports(&self) -> &[RankReport] {
        &self.reports
    }

    /// The regions rank `r` renders in a static mode, in the order its
    /// pixels are sent.
    fn static_regions(&self, region: Region, r: usize, p: usize) -> Vec<Region> {
        let h = region.height;
        // Interleaved: blocks of INTERLEAVE rows (a CPU tile's height: one
        // row at a time would march 1-row tiles) dealt round-robin.
        let block = |b: usize| {
            let y = b * INTERLEAVE;
            Region { x: region.x, y: region.y + y, width: region.width, height: INTERLEAVE.min(h - y) }
        };
        match self.mode {
            Mode::Static => {
                let (y0, y1) = (h * r / p, h * (r + 1) / p);
                if y1 > y0 {
                    vec![Region { x: region.x, y: region.y + y0, width: region.width, height: y1 - y0 }]
                } else {
                    vec![]
                }
            }
            _ => (r..h.div_ceil(INTERLEAVE)).step_by(p).map(block).collect(),
        }
    }

    /// The dynamic mode's tiles of `region`, row-major.
    fn tiles(&self, region: Region) -> Vec<Region> {
        let t = self.tile;
        let mut out = vec![];
        for y in (0..region.height).step_by(t) {
            for x in (0..region.width).step_by(t) {
                out.push(Region {
                    x: region.x + x,
                    y: region.y + y,
                    width: t.min(region.width - x),
                    height: t.min(region.height - y),
                });
            }
        }
        out
    }
}

/// Copies `px` (the pixels of `r`, four words each) into `img` (the
/// pixels of `region`), row by row.
fn place(img: &mut Image, region: Region, r: Region, px: &[f32]) {
    let (w, row_words) = (region.width * 4, r.width * 4);
    let dst = img.pixels.as_flattened_mut();
    for (row, src) in px.chunks_exact(row_words.max(1)).take(r.height).enumerate() {
        let d = (r.y - region.y + row) * w + (r.x - region.x) * 4;
        dst[d..d + row_words].copy_from_slice(src);
    }
}

/// What one rank did during a frame.
#[derive(Default)]
struct Share {
    pixels: Vec<f32>,
    report: RankReport,
    samples: u64,
    skipped: u64,
}

impl Cluster {
    fn render_region(
        &mut self,
        vol: &Volume,
        tf: &TransferFunction,
        p: &RenderParams,
        r: Region,
        share: &mut Share,
    ) -> Result<Vec<[f32; 4]>, RenderError> {
        let mut q = p.clone();
        q.region = Some(r);
        let t = Instant::now();
        let f = self.inner.render(vol, tf, &q)?;
        share.report.render_s += t.elapsed().as_secs_f64();
        share.report.tiles += 1;
        share.samples += f.stats.samples;
        share.skipped += f.stats.cells_skipped;
        if let Some(prof) = &f.profile {
            for t in prof.totals() {
                match share.report.gpu.iter_mut().find(|g| g.0 == t.stage) {
                    Some(g) => {
                        g.1 += t.count;
                        g.2 += t.total_s;
                    }
                    None => share.report.gpu.push((t.stage.clone(), t.count, t.total_s)),
                }
            }
        }
        Ok(f.image.pixels)
    }

    /// Static modes: each rank its regions, gathered on rank 0.
    fn render_static(
        &mut self,
        vol: &Volume,
        tf: &TransferFunction,
        p: &RenderParams,
        region: Region,
        img: &mut Image,
        share: &mut Share,
    ) -> Result<(), RenderError> {
        let (rank, size) = (self.mpi.rank(), self.mpi.size());
        let mine = self.static_regions(region, rank, size);
        if self.mode == Mode::Static {
            // One band (none where there are more ranks than rows): its
            // render's own buffer is what goes.
            if let Some(&r) = mine.first() {
                share.pixels = self.render_region(vol, tf, p, r, share)?.into_flattened();
            }
            return self.gather_bands(region, img, share);
        }
        // Interleaved: rank 0 puts its blocks into the image as they come;
        // the others keep theirs, each in its render's buffer, to send.
        let mut blocks = vec![];
        for r in mine {
            let px = self.render_region(vol, tf, p, r, share)?;
            if rank == 0 {
                place(img, region, r, px.as_flattened());
            } else {
                blocks.push(px.into_flattened());
            }
        }
        let world = self.mpi.world();
        let t = self.mpi.wait_begin();
        share.report.bytes_sent = blocks.iter().map(|b| b.len() as u64 * 4).sum();
        if rank == 0 {
            // Block b of the image is rank b mod P's, a run of whole rows:
            // each other rank's blocks are received straight into their
            // rows (a gather into a buffer and a pass placing it took about
            // 1 ms a frame on the engine).
            let block = INTERLEAVE * region.width * 4;
            mpi::request::scope(|scope| {
                let pending: Vec<_> = img
                    .pixels
                    .as_flattened_mut()
                    .chunks_mut(block)
                    .enumerate()
                    .filter(|(b, _)| b % size != 0)
                    .map(|(b, dst)| {
                        world.process_at_rank((b % size) as i32).immediate_receive_into_with_tag(scope, dst, TAG_BLOCK)
                    })
                    .collect();
                for q in pending {
                    q.wait();
                }
            });
        } else {
            // One message a block, in order (the root's receives match
            // them in order).
            let root = world.process_at_rank(0);
            for b in &blocks {
                root.send_with_tag(&b[..], TAG_BLOCK);
            }
        }
        share.report.comm_s += self.mpi.wait_end(t);
        Ok(())
    }

    /// `static`: every rank's band gathered into rank 0's image.
    fn gather_bands(&mut self, region: Region, img: &mut Image, share: &mut Share) -> Result<(), RenderError> {
        let (rank, size) = (self.mpi.rank(), self.mpi.size());
        let world = self.mpi.world();
        let root = world.process_at_rank(0);
        let t = self.mpi.wait_begin();
        share.report.bytes_sent = share.pixels.len() as u64 * 4;
        if rank == 0 {
            // The bands lie in the image in rank order, whole rows:
            // straight into it (a buffer of its own and a copy cost rank 0
            // fresh pages and a pass over the image a frame).
            let counts: Vec<i32> = (0..size)
                .map(|r| {
                    self.static_regions(region, r, size).iter().map(|g| g.width * g.height * 4).sum::<usize>() as i32
                })
                .collect();
            let displs: Vec<i32> = counts.iter().scan(0, |acc, &c| Some(std::mem::replace(acc, *acc + c))).collect();
            let mut part = PartitionMut::new(img.pixels.as_flattened_mut(), counts, &displs[..]);
            root.gather_varcount_into_root(&share.pixels[..], &mut part);
        } else {
            root.gather_varcount_into(&share.pixels[..]);
        }
        share.report.comm_s += self.mpi.wait_end(t);
        Ok(())
    }

    /// Dynamic mode: rank 0 hands out tiles; the workers render them.
    fn render_dynamic(
        &mut self,
        vol: &Volume,
        tf: &TransferFunction,
        p: &RenderParams,
        region: Region,
        img: &mut Image,
        share: &mut Share,
    ) -> Result<(), RenderError> {
        let (rank, size) = (self.mpi.rank(), self.mpi.size());
        let tiles = self.tiles(region);
        if size == 1 {
            for t in tiles {
                let px = self.render_region(vol, tf, p, t, share)?;
                place(img, region, t, px.as_flattened());
            }
            return Ok(());
        }
        if rank == 0 {
            let world = self.mpi.world();
            let mut next = 0usize;
            let mut assigned: Vec<Option<usize>> = vec![None; size];
            // One tile to every worker, then the next to whichever returns.
            for (w, slot) in assigned.iter_mut().enumerate().skip(1) {
                let t = if next < tiles.len() { next as i32 } else { -1 };
                world.process_at_rank(w as i32).send_with_tag(&t, TAG_TILE);
                share.report.bytes_sent += 4;
                if t >= 0 {
                    *slot = Some(next);
                    next += 1;
                }
            }
            let mut pending = assigned.iter().filter(|a| a.is_some()).count();
            while pending > 0 {
                let t0 = self.mpi.wait_begin();
                let (px, status) = world.any_process().receive_vec_with_tag::<f32>(TAG_PIXELS);
                share.report.idle_s += self.mpi.wait_end(t0);
                let w = status.source_rank() as usize;
                let Some(done) = assigned.get(w).copied().flatten() else {
                    return Err(RenderError::Cluster(format!("rank {w} sent pixels for no tile")));
                };
                let t = tiles[done];
                if px.len() != t.width * t.height * 4 {
                    return Err(RenderError::Cluster(format!(
                        "rank {w} sent {} values for a {}x{} tile",
                        px.len(),
                        t.width,
                        t.height
                    )));
                }
                place(img, region, t, &px);
                let reply = if next < tiles.len() { next as i32 } else { -1 };
                world.process_at_rank(w as i32).send_with_tag(&reply, TAG_TILE);
                share.report.bytes_sent += 4;
                if reply >= 0 {
                    assigned[w] = Some(next);
                    next += 1;
                } else {
                    assigned[w] = None;
                    pending -= 1;
                }
            }
            share.report.comm_s = share.report.idle_s;
        } else {
            let world = self.mpi.world();
            let master = world.process_at_rank(0);
            loop {
                let t0 = self.mpi.wait_begin();
                let (t, _) = master.receive_with_tag::<i32>(TAG_TILE);
                share.report.idle_s += self.mpi.wait_end(t0);
                if t < 0 || t as usize >= tiles.len() {
                    break;
                }
                let px = self.render_region(vol, tf, p, tiles[t as usize], share)?.into_flattened();
                let t1 = Instant::now();
                master.send_with_tag(&px[..], TAG_PIXELS);
                share.report.comm_s += t1.elapsed().as_secs_f64();
                share.report.bytes_sent += px.len() as u64 * 4;
            }
            share.report.comm_s += share.report.idle_s;
        }
        Ok(())
    }

    /// Slabs: this rank's part of the view of its slab `vol`. The cells are
    /// the slab's, in view order: of the slab volume on an axis view; of
    /// the whole lattice on an oblique one, whose set-up is the whole
    /// lattice's (the same pixel grid, principal axis, crossings and `L` as
    /// one process's), the slab placed at its first plane.
    fn slab_part(&self, vol: &Volume, p: &RenderParams) -> Result<SlabPart, RenderError> {
        let lattice = self.lattice.ok_or_else(|| RenderError::Cluster("slabs without the lattice's dims".into()))?;
        let mut q = p.clone();
        let (axis, positive) = match &p.view {
            crate::render::ViewSpec::Axis(v) => (v.axis(), v.positive()),
            crate::render::ViewSpec::Oblique(cam) => {
                let o = crate::render::camera::oblique(cam, lattice, vol.spacing())?;
                (o.axis, o.positive)
            }
            crate::render::ViewSpec::Anatomical(..) => return Err(RenderError::Params(SLABS_VIEWS.into())),
        };
        let (rank, size) = (self.mpi.rank(), self.mpi.size());
        let slab = slab_of(lattice[axis], rank, size);
        // The slab's cells along the axis, from the first plane of the
        // volume they are counted in.
        let (len, first) = match p.view {
            crate::render::ViewSpec::Axis(_) => (vol.dims()[axis], slab.planes.0),
            _ => {
                q.slab = Some(SlabPlacement { lattice, plane0: slab.planes.0 });
                (lattice[axis], 0)
            }
        };
        let (a, b) = (slab.cells.0 - first, slab.cells.1 - first);
        let has_cells = b > a;
        if has_cells {
            q.cells = Some(if positive { (a, b) } else { (len - 1 - b, len - 1 - a) });
        }
        Ok(SlabPart { params: q, has_cells, positive })
    }

    /// Slabs: each rank renders its slab's cells of `vol` (the slab with
    /// its ghost planes) over the whole region; rank 0 gathers the partial
    /// images (direct send: the root must hold the image anyway, and for
    /// the rank counts of one machine or a small cluster one gather beats
    /// binary swap's log P rounds) and composites them in view order,
    /// `(I, T) = (I_front + T_front·I_back, T_front·T_back)`.
    fn render_slabs(
        &mut self,
        vol: &Volume,
        tf: &TransferFunction,
        part: &SlabPart,
        region: Region,
        img: &mut Image,
        share: &mut Share,
    ) -> Result<(), RenderError> {
        let (rank, size) = (self.mpi.rank(), self.mpi.size());
        let px = region.width * region.height;
        let mut mine = vec![[0.0f32; 4]; px];
        if part.has_cells {
            mine = self.render_region(vol, tf, &part.params, region, share)?;
        }
        share.pixels = mine.into_flattened();
        let world = self.mpi.world();
        let root = world.process_at_rank(0);
        let t = self.mpi.wait_begin();
        share.report.bytes_sent = share.pixels.len() as u64 * 4;
        if rank == 0 {
            let mut all = vec![0f32; share.pixels.len() * size];
            root.gather_into_root(&share.pixels[..], &mut all[..]);
            share.report.comm_s += self.mpi.wait_end(t);
            // Front to back: the viewer sees rank 0's slab first on a
            // positive view, the last rank's on a negative one.
            let order: Vec<usize> = if part.positive { (0..size).collect() } else { (0..size).rev().collect() };
            let n = share.pixels.len();
            for (i, out) in img.pixels.iter_mut().enumerate() {
                let (mut ir, mut ig, mut ib, mut t) = (0.0f32, 0.0f32, 0.0f32, 1.0f32);
                for &r in &order {
                    let c = &all[r * n + 4 * i..r * n + 4 * i + 4];
                    ir = t.mul_add(c[0], ir);
                    ig = t.mul_add(c[1], ig);
                    ib = t.mul_add(c[2], ib);
                    t *= 1.0 - c[3];
                }
                *out = [ir, ig, ib, 1.0 - t];
            }
        } else {
            root.gather_into(&share.pixels[..]);
            share.report.comm_s += self.mpi.wait_end(t);
        }
        Ok(())
    }

    /// Gathers every rank's report and sums the samples on rank 0: the
    /// numbers as seven f64 per rank, the GPU stages as JSON text.
    fn gather_reports(&mut self, share: &Share) -> (u64, u64) {
        let size = self.mpi.size();
        let r = &share.report;
        let mine = [
            r.render_s,
            r.tiles as f64,
            r.idle_s,
            r.comm_s,
            r.bytes_sent as f64,
            share.samples as f64,
            share.skipped as f64,
        ];
        let stages = serde_json::to_vec(&r.gpu).unwrap_or_default();
        let world = self.mpi.world();
        let root = world.process_at_rank(0);
        if self.mpi.rank() == 0 {
            let mut all = vec![0f64; 7 * size];
            root.gather_into_root(&mine[..], &mut all[..]);
            let mut lens = vec![0i32; size];
            root.gather_into_root(&(stages.len() as i32), &mut lens[..]);
            let displs: Vec<i32> = lens.iter().scan(0, |acc, &c| Some(std::mem::replace(acc, *acc + c))).collect();
            let mut text = vec![0u8; lens.iter().map(|&l| l as usize).sum()];
            {
                let mut part = PartitionMut::new(&mut text[..], lens.clone(), &displs[..]);
                root.gather_varcount_into_root(&stages[..], &mut part);
            }
            self.reports = all
                .chunks_exact(7)
                .enumerate()
                .map(|(rank, c)| {
                    let (a, b) = (displs[rank] as usize, (displs[rank] + lens[rank]) as usize);
                    RankReport {
                        rank,
                        render_s: c[0],
                        tiles: c[1] as usize,
                        idle_s: c[2],
                        comm_s: c[3],
                        bytes_sent: c[4] as u64,
                        gpu: serde_json::from_slice(&text[a..b]).unwrap_or_default(),
                    }
                })
                .collect();
            let samples = all.chunks_exact(7).map(|c| c[5] as u64).sum();
            let skipped = all.chunks_exact(7).map(|c| c[6] as u64).sum();
            (samples, skipped)
        } else {
            root.gather_into(&mine[..]);
            root.gather_into(&(stages.len() as i32));
            root.gather_varcount_into(&stages[..]);
            (0, 0)
        }
    }
}

impl Backend for Cluster {
    fn name(&self) -> &str {
        self.inner.name()
    }

    fn render(&mut self, vol: &Volume, tf: &TransferFunction, p: &RenderParams) -> Result<Frame, RenderError> {
        let start = Instant::now();
        let part = if self.mode == Mode::Slabs { Some(self.slab_part(vol, p)?) } else { None };
        let setup = part.as_ref().map_or(p, |s| &s.params).setup(vol)?;
        let (full_w, full_h) = setup.image_size();
        let region = p.region_in(&setup);
        // Test-only faults: a rank that fails, a rank that never answers.
        let this = |var: &str| std::env::var(var).ok().and_then(|r| r.parse::<usize>().ok()) == Some(self.mpi.rank());
        if this("OCRAY_FAULT_RANK") {
            return Err(RenderError::Cluster("fault injected (OCRAY_FAULT_RANK)".into()));
        }
        if this("OCRAY_FAULT_HANG_RANK") {
            loop {
                std::thread::sleep(Duration::from_secs(3600));
            }
        }
        let root = self.mpi.rank() == 0;
        let mut img = Image::new(if root { region.width } else { 0 }, if root { region.height } else { 0 });
        let mut share = Share::default();
        match (&part, self.mode) {
            (Some(part), _) => self.render_slabs(vol, tf, part, region, &mut img, &mut share)?,
            (None, Mode::Dynamic) => self.render_dynamic(vol, tf, p, region, &mut img, &mut share)?,
            _ => self.render_static(vol, tf, p, region, &mut img, &mut share)?,
        }
        let (samples, cells_skipped) = self.gather_reports(&share);
        let stats = Stats { seconds: start.elapsed().as_secs_f64(), samples, cells_skipped, setup_seconds: 0.0 };
        let region = if root { region } else { Region { x: region.x, y: region.y, width: 0, height: 0 } };
        Ok(Frame { image: img, region, full_width: full_w, full_height: full_h, stats, profile: None })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every lattice plane is owned by exactly one rank, within the planes
    /// that rank holds, however many ranks (more than cells too).
    #[test]
    fn each_plane_is_owned_once() {
        for len in 1..12 {
            for p in 1..=14 {
                let mut next = 0;
                for r in 0..p {
                    let s = slab_of(len, r, p);
                    assert_eq!(s.owned.0, next, "len {len} p {p} r {r}");
                    assert!(s.owned.0 >= s.planes.0 && s.owned.1 <= s.planes.1 + 1, "len {len} p {p} r {r}");
                    next = s.owned.1;
                }
                assert_eq!(next, len, "len {len} p {p}");
            }
        }
    }
}

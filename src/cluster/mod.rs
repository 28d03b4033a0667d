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

//!
//! This file holds the modes, the reports and the backend; `transport`
//! the MPI environment and the volume's broadcast, `wire` the volume's
//! header on the wire and the message tags, and one file per way of
//! sharing the image out: `static_modes` (`static`, `static-interleaved`),
//! `dynamic` and `slabs`.

mod dynamic;
mod slabs;
mod static_modes;
mod transport;
mod wire;

pub use slabs::{slab_of, Slab, SLABS_VIEWS};
pub use static_modes::INTERLEAVE;
pub use transport::{Mpi, DEFAULT_TIMEOUT_S};

use crate::image::Image;
use crate::render::{Backend, Frame, Region, RenderError, RenderParams, Stats};
use crate::tf::TransferFunction;
use crate::volume::Volume;
use mpi::datatype::PartitionMut;
use mpi::traits::*;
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
            (Some(part), _) => self.render_slabs(vol, tf, part, &setup, region, &mut img, &mut share)?,
            (None, Mode::Dynamic) => self.render_dynamic(vol, tf, p, region, &mut img, &mut share)?,
            _ => self.render_static(vol, tf, p, region, &mut img, &mut share)?,
        }
        let (samples, cells_skipped) = self.gather_reports(&share);
        let stats = Stats { seconds: start.elapsed().as_secs_f64(), samples, cells_skipped, setup_seconds: 0.0 };
        let region = if root { region } else { Region { x: region.x, y: region.y, width: 0, height: 0 } };
        Ok(Frame { image: img, region, full_width: full_w, full_height: full_h, stats, profile: None })
    }
}

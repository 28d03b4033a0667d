//! The multi-threaded CPU renderer: the reference the GPU is checked against.
//!
//! Slice order, as in the paper: a worker takes a tile of rays and marches
//! it cell by cell; per cell it forms the N samples of every ray of the tile
//! (structure of arrays, so the inner loops vectorise), classifies, corrects,
//! shades and composites. Empty cells of a tile (TF opacity zero over the
//! cell's value range) are skipped; that never changes a bit of the image.
//! Each ray's arithmetic is independent of the tiling, so the image is
//! bit-identical for any thread count.

mod bricks;
mod classify;
mod gather;
mod kernels;
mod oblique;
mod occupancy;
mod project;
mod rays;
mod scalar;
mod scratch;
mod tile;
mod views;

pub use classify::TfSegments;

use crate::correction::Correction;
use crate::image::Image;
use crate::render::{Backend, Frame, Normalise, Oblique, Region, RenderError, RenderParams, Setup, Stats, ViewSpec};
use crate::tables::{self, CellTable, IntTable};
use crate::tf::TransferFunction;
use crate::volume::{Peek, Scaling, Volume, Voxel, Voxels};
use rayon::prelude::*;
use std::sync::{Arc, Mutex};
use std::time::Instant;
use tile::{Classifier, TileJob};

/// Tile width (image columns) and height (rows) of one work item.
pub const TILE: (usize, usize) = (32, 8);

/// The oblique march's tile.
pub const OBLIQUE_TILE: (usize, usize) = (32, 16);

/// Bytes per ray and sample of a worker's per-sample buffers (the four
/// channels and, in the oblique march, the scalars, indices, cell opacities
/// and factors: at most eight f32 arrays of `rays·N`).
const SAMPLE_BUFFER_BYTES: u64 = 8 * 4;

/// Checks that the workers' per-sample buffers at N = `n` (each worker's
/// tile of at most `rays` rays) fit in the memory left, so that a large N
/// is an error naming it, not an allocation abort mid-frame.
fn check_sample_buffers(n: usize, rays: usize, workers: usize) -> Result<(), RenderError> {
    let bytes =
        (rays as u64).saturating_mul(n as u64).saturating_mul(SAMPLE_BUFFER_BYTES).saturating_mul(workers as u64);
    crate::input::check_memory(bytes, &format!("N = {n} (the workers' per-sample buffers)"))
        .map_err(RenderError::Params)
}

/// The CPU backend. Keeps its classification tables between calls, so
/// repeated frames with the same TF and settings skip the set-up.
#[derive(Default)]
pub struct CpuBackend {
    cache: Option<(TableKey, Tables)>,
    cell_cache: Option<(TableKey, Arc<CellTable>)>,
    pool: Option<(usize, Arc<rayon::ThreadPool>)>,
    /// The last volume's bricks (oblique skipping), by volume id.
    bricks: Option<(u64, Arc<bricks::Bricks>)>,
    /// The last oblique frame's lookup tables.
    oblique_tables: Option<(ObliqueKey, Arc<oblique::ObliqueTables>)>,
    /// The last per-ray frame's runs table (integer volumes, skipping).
    rays_runs: Option<(ObliqueKey, Arc<rays::Runs>)>,
    /// The last axis frame's per-value lookups (integer volumes).
    luts: Option<(LutsKey, tile::Luts)>,
    /// The last axis frame's transparent-brick flags, by volume id and the
    /// lookups' key.
    brick_flags: Option<(BrickFlagsKey, Arc<Vec<bool>>)>,
    /// Tables being built ahead ([`Backend::prefetch`]), by key.
    pending: Option<(TableKey, std::sync::mpsc::Receiver<Option<Built>>)>,
    /// Integer tables the renders built themselves.
    tables_built: usize,
    /// The instruction set of the march.
    isa: Isa,
}

/// The tables of a key made ahead: the q- and pair tables, the cell table.
type Built = (Option<Tables>, Option<Arc<CellTable>>);

/// What an axis frame's brick flags depend on: the volume and the lookups.
type BrickFlagsKey = (u64, LutsKey);

/// What an axis job's per-value lookups depend on.
#[derive(Clone, Debug, PartialEq)]
struct LutsKey {
    table: TableKey,
    shading: bool,
    skipping: bool,
}

/// What the oblique march's tables depend on.
#[derive(Clone, Debug, PartialEq)]
struct ObliqueKey {
    volume: u64,
    tf: TransferFunction,
    lo: u64,
    hi: u64,
    shading: bool,
    skipping: bool,
}

impl ObliqueKey {
    /// The key of `p`'s frame of `vol` through `tf`.
    fn of(vol: &Volume, tf: &TransferFunction, p: &RenderParams) -> ObliqueKey {
        let (lo, hi) = p.lo_hi(vol);
        ObliqueKey {
            volume: vol.id(),
            tf: tf.clone(),
            lo: lo.to_bits(),
            hi: hi.to_bits(),
            shading: p.shading,
            skipping: p.skipping,
        }
    }
}

/// The q-table and, for small ranges, the per-pair CTF factors.
type Tables = (Arc<IntTable>, Option<Arc<Vec<f32>>>);

/// What an integer table depends on.
#[derive(Clone, Debug, PartialEq)]
struct TableKey {
    smin: i32,
    smax: i32,
    n: usize,
    scaling: Option<(u32, u32)>,
    lo: u64,
    hi: u64,
    tf: TransferFunction,
    mode: Correction,
    /// The per-pair tables pay for themselves ([`tables::pairs_pay`]).
    pairs: bool,
}

/// The table key of an axis frame of integer values in `range` with
/// `scaling`, normalised by `norm`, through `tf` with `p`, whose view has
/// `ray_cells` ray-cells.
fn key_of(
    (smin, smax): (i32, i32),
    scaling: Option<Scaling>,
    norm: Normalise,
    tf: &TransferFunction,
    p: &RenderParams,
    ray_cells: u64,
) -> TableKey {
    let span = (smax as i64 - smin as i64 + 1) as usize;
    TableKey {
        smin,
        smax,
        n: p.oversample,
        scaling: scaling.map(|s| (s.slope.to_bits(), s.inter.to_bits())),
        lo: norm.lo.to_bits(),
        hi: norm.hi.to_bits(),
        tf: tf.clone(),
        mode: p.correction,
        pairs: tables::pairs_pay(span, p.oversample, ray_cells),
    }
}

/// The q-table of `key` and, for small ranges, the per-pair CTF factors,
/// built on the calling worker's pool.
fn build_tables(key: &TableKey, scaling: Option<Scaling>, norm: Normalise) -> Option<Tables> {
    let t = Arc::new(IntTable::build(key.smin, key.smax, key.n, scaling, norm, &key.tf, key.mode, 1.0)?);
    // u8-sized value ranges also get a per-cell table of the CTF factor,
    // indexed by the cell's two stored values.
    let span = (key.smax as i64 - key.smin as i64 + 1) as usize;
    let p = tables::has_pairs(key.mode, key.n, span, key.pairs)
        .then(|| Arc::new(tables::ctf_pair_table(&t, key.smin, key.smax, key.n, key.mode)));
    Some((t, p))
}

/// The cell table of `key` (from its pair table, where it has one).
fn build_cells(key: &TableKey, scaling: Option<Scaling>, norm: Normalise, pairs: Option<&[f32]>) -> Option<CellTable> {
    CellTable::build(key.smin, key.smax, key.n, scaling, norm, &key.tf, key.mode, pairs)
}

impl CpuBackend {
    /// A new backend.
    pub fn new() -> CpuBackend {
        CpuBackend::default()
    }

    /// A new backend whose march runs in `isa`.
    pub fn with_isa(isa: Isa) -> CpuBackend {
        CpuBackend { isa, ..CpuBackend::default() }
    }

    /// How many times a render built its integer tables itself (neither
    /// kept from an earlier frame nor made ahead by [`Backend::prefetch`]).
    pub fn tables_built(&self) -> usize {
        self.tables_built
    }

    /// Takes the tables made ahead for `key` into the caches, waiting for
    /// them where they are still being built; tables made for another key
    /// are dropped.
    fn take_prefetched(&mut self, key: &TableKey) {
        let Some((k, built)) = self.pending.take() else { return };
        if k != *key {
            return;
        }
        if let Ok(Some((tables, cells))) = built.recv() {
            if let Some(t) = tables {
                self.cache = Some((k.clone(), t));
            }
            if let Some(c) = cells {
                self.cell_cache = Some((k, c));
            }
        }
    }

    /// The q-table (and CTF pair table) of `key`: the cached one, or built
    /// on the pool's threads.
    fn table(
        &mut self,
        pool: &rayon::ThreadPool,
        key: TableKey,
        scaling: Option<Scaling>,
        norm: Normalise,
    ) -> Option<Tables> {
        if let Some((k, t)) = &self.cache {
            if *k == key {
                return Some(t.clone());
            }
        }
        self.tables_built += 1;
        let (t, p) = pool.install(|| build_tables(&key, scaling, norm))?;
        self.cache = Some((key, (t.clone(), p.clone())));
        Some((t, p))
    }

    /// The cell table of `key`: the cached one, or built on the pool's
    /// threads.
    fn cells(
        &mut self,
        pool: &rayon::ThreadPool,
        key: TableKey,
        scaling: Option<Scaling>,
        norm: Normalise,
        pairs: Option<&[f32]>,
    ) -> Option<Arc<CellTable>> {
        if let Some((k, c)) = &self.cell_cache {
            if *k == key {
                return Some(c.clone());
            }
        }
        let c = Arc::new(pool.install(|| build_cells(&key, scaling, norm, pairs))?);
        self.cell_cache = Some((key, c.clone()));
        Some(c)
    }

    /// The bricks of `vol`, built once per volume.
    fn bricks_of(&mut self, vol: &Volume, threads: Option<usize>) -> Result<Arc<bricks::Bricks>, RenderError> {
        if let Some((id, b)) = &self.bricks {
            if *id == vol.id() {
                return Ok(b.clone());
            }
        }
        let pool = self.pool(threads)?;
        let b = Arc::new(pool.install(|| bricks::Bricks::build(vol)));
        self.bricks = Some((vol.id(), b.clone()));
        Ok(b)
    }

    /// The worker pool of `threads` threads (all cores by default), made
    /// once: the tables are built and the tiles marched on the same
    /// threads (a second pool's workers would still spin while the march
    /// runs).
    fn pool(&mut self, threads: Option<usize>) -> Result<Arc<rayon::ThreadPool>, RenderError> {
        let want = threads.unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1));
        if want == 0 || want > 1024 {
            return Err(RenderError::Params(format!("threads must be between 1 and 1024, got {want}")));
        }
        if self.pool.as_ref().map(|(n, _)| *n) != Some(want) {
            // One worker to a CPU where the pool covers every CPU this
            // process may run on: unpinned, a woken worker was often queued
            // behind the busy one on the CPU that woke it and started 2-4
            // ms late (a one-shot engine frame, N = 1: median 5.9 -> 4.7
            // ms). Fewer threads than CPUs leave the kernel to place them.
            let cpus = core_affinity::get_core_ids().unwrap_or_default();
            let pin = want > 1 && cpus.len() == want;
            let pool = rayon::ThreadPoolBuilder::new()
                .start_handler(move |i| {
                    if pin {
                        // A refusal leaves the worker unpinned: only its
                        // placement changes.
                        core_affinity::set_for_current(cpus[i]);
                    }
                })
                .num_threads(want)
                .build()
                .map_err(|source| RenderError::Threads { threads: want, source })?;
            self.pool = Some((want, Arc::new(pool)));
        }
        Ok(self.pool.as_ref().map(|(_, p)| p.clone()).expect("pool was just set"))
    }
}

impl Backend for CpuBackend {
    fn name(&self) -> &str {
        "cpu"
    }

    fn warm_up(&mut self, p: &RenderParams) -> Result<(), RenderError> {
        self.pool(p.threads).map(|_| ())
    }

    /// The volume's bricks, which every skipping march uses: the axis march
    /// for the integer volumes whose TF has transparent runs, the oblique
    /// and per-ray marches for all.
    fn index(&mut self, vol: &Volume, p: &RenderParams) -> Result<(), RenderError> {
        if p.skipping {
            self.bricks_of(vol, p.threads)?;
        }
        Ok(())
    }

    /// Builds an axis view's integer tables on a helper thread while the
    /// caller loads the volume (they are most of a one-shot unshaded
    /// frame's set-up: 0.6-1.3 ms of 4-5 ms for the engine at N = 5), where
    /// `peek` gives every value they depend on: u8 without scaling, and
    /// pair tables that pay for any view.
    fn prefetch(&mut self, peek: &Peek, tf: &TransferFunction, p: &RenderParams) {
        let (ViewSpec::Axis(_), Some(range), Some(default)) = (&p.view, peek.integer_range(), peek.default_lo_hi())
        else {
            return;
        };
        // One thread in all (`--threads 1`, or one CPU): a helper would
        // only take turns with the load.
        let one = p.threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())) == 1;
        if one || p.check_scalars().is_err() {
            return;
        }
        let (lo, hi) = p.lo_hi_with(default);
        let norm = Normalise { lo, hi };
        // With no view yet, 0 ray-cells: tables that pay only for a large
        // view are left to the render.
        let key = key_of(range, peek.scaling, norm, tf, p, 0);
        if !key.pairs || self.cache.as_ref().is_some_and(|(k, _)| *k == key) {
            return;
        }
        let span = (range.1 as i64 - range.0 as i64 + 1) as usize;
        // A thread of its own, unpinned, which the kernel runs on a CPU the
        // load leaves free. Split over the pinned workers, the build's last
        // rows waited behind the load on its CPU, and the whole process
        // took longer than with no tables made ahead (the engine at N = 5,
        // CTF: 22.5 against 21.4 ms); on a helper it takes less (16.5
        // against 17.5 ms). Its parallel loops run on it alone.
        let Ok(helper) = rayon::ThreadPoolBuilder::new().num_threads(1).build() else { return };
        let cells = tables::has_cells(p.shading, span, true);
        let (send, built) = std::sync::mpsc::sync_channel(1);
        let (k, scaling) = (key.clone(), peek.scaling);
        // The job runs to its end after `helper` is dropped here.
        helper.spawn(move || {
            // A panic in a spawned job would abort the process; caught, it
            // leaves the render to build the tables (and meet it there).
            let made = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                let tables = build_tables(&k, scaling, norm);
                let cells = match (&tables, cells) {
                    (Some((_, pairs)), true) => build_cells(&k, scaling, norm, pairs.as_deref().map(|v| v.as_slice())),
                    _ => None,
                };
                (tables, cells.map(Arc::new))
            }));
            // The render may have moved on (another key): nobody listens.
            let _ = send.send(made.ok());
        });
        self.pending = Some((key, built));
    }

    fn render(&mut self, vol: &Volume, tf: &TransferFunction, p: &RenderParams) -> Result<Frame, RenderError> {
        let setup = p.setup(vol)?;
        self.render_prepared(vol, tf, p, &setup)
    }
}

impl CpuBackend {
    /// Renders with a prepared set-up (`render` prepares it with
    /// [`crate::render::prepare`]; tests pass
    /// [`crate::render::camera::prepare_general`]'s to force the oblique
    /// march on an axis camera).
    pub fn render_with(
        &mut self,
        vol: &Volume,
        tf: &TransferFunction,
        p: &RenderParams,
        setup: &Setup,
    ) -> Result<Frame, RenderError> {
        p.validate_setup(setup)?;
        self.render_prepared(vol, tf, p, setup)
    }

    /// [`CpuBackend::render_with`] once the parameters are checked.
    fn render_prepared(
        &mut self,
        vol: &Volume,
        tf: &TransferFunction,
        p: &RenderParams,
        setup: &Setup,
    ) -> Result<Frame, RenderError> {
        let start = Instant::now();
        // One sample a cell: every correction is classic's 1 - (1 - α)^L
        // (SPEC 4), the same bits, and classic's tables (the correction
        // folded into the classification) are the fastest way there: the
        // engine along 1,0.6,2 at N = 1 took 1.5x classic's time as CTF.
        let normalised;
        let p = if p.oversample == 1 && matches!(p.correction, Correction::Ctf | Correction::CtfQuadratic) {
            normalised = RenderParams { correction: Correction::Classic, ..p.clone() };
            &normalised
        } else {
            p
        };
        let (full_w, full_h) = setup.image_size();
        let region = p.region_in(setup);
        let geo = match setup {
            Setup::Axis(g) => *g,
            Setup::Oblique(o) => return self.render_oblique(vol, tf, p, o, region, start),
            Setup::Rays(r) => return self.render_rays(vol, tf, p, r, region, start),
        };
        let (lo, hi) = p.lo_hi(vol);
        let norm = Normalise { lo, hi };
        let n = p.oversample;

        // Integer volumes use the exact q-table when it is small enough.
        let pool = self.pool(p.threads)?;
        check_sample_buffers(n, 2 * TILE.0 * TILE.1, pool.current_num_threads())?;
        let int_range = vol.integer_range();
        let mut tables = None;
        let mut cells = None;
        let mut luts_key = None;
        if let Some((smin, smax)) = int_range {
            let span = (smax as i64 - smin as i64 + 1) as usize;
            let key = key_of((smin, smax), vol.scaling(), norm, tf, p, setup.ray_cells());
            self.take_prefetched(&key);
            // The per-sample tables: the main path, and for the cell path
            // the one cell per ray where early termination falls inside.
            luts_key = Some(LutsKey { table: key.clone(), shading: p.shading, skipping: p.skipping });
            tables = self.table(&pool, key.clone(), vol.scaling(), norm);
            if tables::has_cells(p.shading, span, key.pairs) {
                let pairs = tables.as_ref().and_then(|(_, p)| p.clone());
                cells = self
                    .cells(&pool, key, vol.scaling(), norm, pairs.as_deref().map(|v| v.as_slice()))
                    .map(|c| (c, smin));
            }
        }
        let classifier = match (cells, tables) {
            (Some((cells, smin)), Some((table, pairs))) => Classifier::Cells { cells, smin, table, pairs },
            (_, Some((t, pairs))) => Classifier::Table { table: t, pairs },
            (_, None) => Classifier::Float { seg: TfSegments::new(tf) },
        };

        let cached = self.luts.as_ref().filter(|(k, _)| Some(k) == luts_key.as_ref()).map(|(_, l)| l.clone());
        let mut job = TileJob::new(vol, tf, p, geo, norm, classifier, cached);
        if let Some(k) = luts_key {
            self.luts = Some((k.clone(), job.luts()));
            if job.has_clear_runs() {
                let bricks = self.bricks_of(vol, p.threads)?;
                let key = (vol.id(), k);
                let flags = match &self.brick_flags {
                    Some((k, f)) if *k == key => f.clone(),
                    _ => Arc::new(pool.install(|| bricks.flags(|lo, hi| job.empty(lo, hi)))),
                };
                self.brick_flags = Some((key, flags.clone()));
                job = job.with_bricks(tile::BrickFlags { bricks, flags });
            }
        }
        let tiles: Vec<Region> = tiles_of(region, job.tile());
        let setup = start.elapsed().as_secs_f64();
        let done = march((&pool, self.isa), vol, region, &tiles, &job);

        let (c0, c1) = p.cell_range(geo.depth.len.saturating_sub(1));
        Ok(assemble(region, done, c1 - c0, n, (full_w, full_h), (start, setup)))
    }

    /// What an oblique march reuses: the volume's bricks (skipping), and the
    /// key and cached lookup tables of this volume, TF and normalisation.
    #[allow(clippy::type_complexity)]
    fn oblique_inputs(
        &mut self,
        vol: &Volume,
        tf: &TransferFunction,
        p: &RenderParams,
    ) -> Result<(Option<Arc<bricks::Bricks>>, ObliqueKey, Option<Arc<oblique::ObliqueTables>>), RenderError> {
        let bricks = if p.skipping { Some(self.bricks_of(vol, p.threads)?) } else { None };
        let key = ObliqueKey::of(vol, tf, p);
        let cached = self.oblique_tables.as_ref().filter(|(k, _)| *k == key).map(|(_, t)| t.clone());
        Ok((bricks, key, cached))
    }

    /// The oblique march (SPEC 7) over `region`'s tiles.
    fn render_oblique(
        &mut self,
        vol: &Volume,
        tf: &TransferFunction,
        p: &RenderParams,
        o: &Oblique,
        region: Region,
        start: Instant,
    ) -> Result<Frame, RenderError> {
        let (lo, hi) = p.lo_hi(vol);
        let (bricks, key, cached) = self.oblique_inputs(vol, tf, p)?;
        let part = p.oblique_part(vol, o)?;
        let pool = self.pool(p.threads)?;
        check_sample_buffers(p.oversample, OBLIQUE_TILE.0 * OBLIQUE_TILE.1, pool.current_num_threads())?;
        let job = pool
            .install(|| oblique::ObliqueJob::new(vol, tf, p, o, part, Normalise { lo, hi }, bricks.as_deref(), cached));
        self.oblique_tables = Some((key, job.tables()));
        let tiles = tiles_of(region, OBLIQUE_TILE);
        let setup = start.elapsed().as_secs_f64();
        let done = march((&pool, self.isa), vol, region, &tiles, &job);
        let cells = part.1 .1 - part.1 .0;
        Ok(assemble(region, done, cells, p.oversample, (o.width, o.height), (start, setup)))
    }
}

/// A tile march (axis or oblique): renders one tile of rays with a
/// worker's scratch buffers.
pub(crate) trait March: Sync {
    /// Per-worker buffers, reused from tile to tile.
    type Scratch: Default + Send;
    /// Renders tile `t` into `px` (its pixels, row by row); returns the
    /// ray-cells skipped.
    fn run<T: Voxel>(&self, data: &[T], t: Region, sc: &mut Self::Scratch, px: &mut Vec<[f32; 4]>) -> u64;
}

/// The instruction set the CPU march runs in. The two give bit-identical
/// images (the same IEEE operations, on wider vectors), so this is a
/// matter of speed only.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Isa {
    /// The widest this CPU has: the march compiled for AVX-512 (x86-64-v4)
    /// where the CPU has it, the baseline elsewhere.
    #[default]
    Best,
    /// The build's baseline (x86-64-v3) on any CPU.
    Baseline,
}

impl Isa {
    /// What this runs on this CPU, as the result files name it: `avx512`
    /// or `avx2` (the baseline, x86-64-v3).
    pub fn name(self) -> &'static str {
        match (self, Isa::best_available()) {
            (Isa::Best, "avx512") => "avx512",
            _ => "avx2",
        }
    }

    /// What [`Isa::Best`] runs on this CPU, in words: the features of
    /// `run_best`'s target (the attribute takes a literal, so they are
    /// spelled twice).
    pub fn best_available() -> &'static str {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512bw")
            && std::arch::is_x86_feature_detected!("avx512cd")
            && std::arch::is_x86_feature_detected!("avx512dq")
            && std::arch::is_x86_feature_detected!("avx512vl")
        {
            return "avx512";
        }
        "baseline"
    }
}

/// One tile of `job` in `isa`.
#[inline(always)]
fn run_in<J: March, T: Voxel>(
    isa: Isa,
    job: &J,
    data: &[T],
    t: Region,
    sc: &mut J::Scratch,
    px: &mut Vec<[f32; 4]>,
) -> u64 {
    match isa {
        Isa::Best => run_best(job, data, t, sc, px),
        Isa::Baseline => job.run(data, t, sc, px),
    }
}

/// A tile of `job` in the widest instruction set this CPU has; detection
/// runs once. The marches' tile loops are inlined into it, and the oblique
/// march's inner loops with them (`#[inline(always)]`), so that those
/// vectorise for its features. The shading loops and the axis march's
/// inner loops stay functions of their own, in the baseline: forced inline
/// they made the baseline copy slower (register pressure) and this one no
/// faster.
#[multiversion::multiversion(targets("x86_64+avx512f+avx512bw+avx512cd+avx512dq+avx512vl"))]
fn run_best<J: March, T: Voxel>(job: &J, data: &[T], t: Region, sc: &mut J::Scratch, px: &mut Vec<[f32; 4]>) -> u64 {
    job.run(data, t, sc, px)
}

/// A worker's scratch buffers and tile pixels, reused from tile to tile.
type WorkerState<J> = (<J as March>::Scratch, Vec<[f32; 4]>);

/// Runs `job` over `tiles` (of `region`) on the pool's workers, in the
/// stored voxel type; returns the region's image and the ray-cells
/// skipped. Each worker reuses one pixel buffer and copies each tile into
/// the image as it finishes: no buffer per tile, whose fresh pages a
/// one-shot render would fault in. The tiles lie in bands of rows (their
/// height, from the region's top), each band its own lock: a copy that
/// faults in the image's fresh pages holds up no other band (one lock for
/// the image cost the workers 0.15-1 ms of waiting in a 4 ms one-shot).
fn march<J: March>(
    (pool, isa): (&rayon::ThreadPool, Isa),
    vol: &Volume,
    region: Region,
    tiles: &[Region],
    job: &J,
) -> (Image, u64) {
    let mut image = Image::new(region.width, region.height);
    let band_rows = tiles.iter().map(|t| t.height).max().unwrap_or(1).max(1);
    let bands: Vec<Mutex<&mut [[f32; 4]]>> =
        image.pixels.chunks_mut(region.width.max(1) * band_rows).map(Mutex::new).collect();
    let skipped = std::sync::atomic::AtomicU64::new(0);
    let one = |(sc, px): &mut WorkerState<J>, t: &Region| {
        let n = match vol.voxels() {
            Voxels::U8(v) => run_in(isa, job, v, *t, sc, px),
            Voxels::U16(v) => run_in(isa, job, v, *t, sc, px),
            Voxels::I16(v) => run_in(isa, job, v, *t, sc, px),
            Voxels::F32(v) => run_in(isa, job, v, *t, sc, px),
        };
        skipped.fetch_add(n, std::sync::atomic::Ordering::Relaxed);
        let top = t.y - region.y;
        // A lock poisoned by a panicking worker still holds whole rows;
        // that panic reaches the caller through the pool.
        let mut band = bands[top / band_rows].lock().unwrap_or_else(|e| e.into_inner());
        for row in 0..t.height {
            let dst = (top % band_rows + row) * region.width + (t.x - region.x);
            band[dst..dst + t.width].copy_from_slice(&px[row * t.width..(row + 1) * t.width]);
        }
    };
    if pool.current_num_threads() == 1 || tiles.len() == 1 {
        // One worker's work on the calling thread: handing it to the pool
        // costs two thread switches, which is most of a small region's
        // time (a dynamic cluster worker renders many one-tile regions).
        let mut state = (J::Scratch::default(), Vec::new());
        tiles.iter().for_each(|t| one(&mut state, t));
    } else {
        // One rayon job per tile: by default rayon cuts the tiles into a
        // few runs that it never splits again, and a worker that finished
        // its runs idled while another still marched a quarter of the
        // image (an oblique engine frame: 21 ms, 18 ms so). Each worker
        // keeps its own buffers from tile to tile.
        let slots: Vec<Mutex<WorkerState<J>>> = (0..pool.current_num_threads()).map(|_| Mutex::default()).collect();
        pool.install(|| {
            tiles.par_iter().with_max_len(1).for_each(|t| {
                let slot = rayon::current_thread_index().unwrap_or(0) % slots.len();
                // Only this worker takes its slot. Should a tile ever wait
                // on rayon inside (and so run another tile on this thread)
                // the slot is taken: fresh buffers then, never a deadlock.
                // A poisoned slot holds a panicking tile's buffers, which
                // the next tile resizes.
                match slots[slot].try_lock() {
                    Ok(mut state) => one(&mut state, t),
                    Err(std::sync::TryLockError::Poisoned(e)) => one(&mut e.into_inner(), t),
                    Err(std::sync::TryLockError::WouldBlock) => one(&mut WorkerState::<J>::default(), t),
                }
            })
        });
    }
    drop(bands);
    (image, skipped.into_inner())
}

/// The region's frame from its image and counts.
fn assemble(
    region: Region,
    (image, skipped): (Image, u64),
    cells: usize,
    n: usize,
    (full_width, full_height): (usize, usize),
    (start, setup): (Instant, f64),
) -> Frame {
    let cells = cells as u64;
    let stats = Stats {
        seconds: start.elapsed().as_secs_f64(),
        samples: cells * n as u64 * (region.width * region.height) as u64,
        cells_skipped: skipped,
        setup_seconds: setup,
    };
    Frame { image, region, full_width, full_height, stats, profile: None }
}

/// Splits a region into tiles of at most `tile`.
fn tiles_of(r: Region, tile: (usize, usize)) -> Vec<Region> {
    let mut out = vec![];
    let mut y = r.y;
    while y < r.y + r.height {
        let h = tile.1.min(r.y + r.height - y);
        let mut x = r.x;
        while x < r.x + r.width {
            let w = tile.0.min(r.x + r.width - x);
            out.push(Region { x, y, width: w, height: h });
            x += w;
        }
        y += h;
    }
    out
}

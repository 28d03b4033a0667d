//! The MPI environment: ranks, the watchdog that ends a stuck job, and
//! what rank 0 sends the others before a frame (the volume, the slabs,
//! the lattice, the auto TF's histogram).

use super::slabs::slab_of;
use super::wire::{header_bytes, header_of, volume_of, TAG_SLAB};
use crate::render::{Normalise, RenderError};
use crate::tf::{self, TfError, TransferFunction};
use crate::volume::Volume;
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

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
    pub(super) fn world(&self) -> SimpleCommunicator {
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
    pub(super) fn wait_begin(&self) -> Instant {
        self.waiting_since.store(self.start.elapsed().as_millis() as u64 + 1, Ordering::Relaxed);
        Instant::now()
    }

    /// Marks its end; returns the seconds waited.
    pub(super) fn wait_end(&self, t: Instant) -> f64 {
        self.waiting_since.store(0, Ordering::Relaxed);
        t.elapsed().as_secs_f64()
    }
}

impl Drop for Mpi {
    fn drop(&mut self) {
        self.done.store(true, Ordering::Relaxed);
    }
}

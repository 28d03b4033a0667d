//! `static` (equal contiguous row bands, gathered with `MPI_Gatherv`) and
//! `static-interleaved` (blocks of [`INTERLEAVE`] rows dealt round-robin).

use super::wire::TAG_BLOCK;
use super::{place, Cluster, Mode, Share};
use crate::image::Image;
use crate::render::{Region, RenderError, RenderParams};
use crate::tf::TransferFunction;
use crate::volume::Volume;
use mpi::datatype::PartitionMut;
use mpi::traits::*;

/// Rows per block of `static-interleaved`.
pub const INTERLEAVE: usize = 8;

impl Cluster {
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

    /// Static modes: each rank its regions, gathered on rank 0.
    pub(super) fn render_static(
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
}

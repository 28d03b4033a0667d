//! `dynamic`: rank 0, the master, hands out tiles to whichever worker is
//! idle and renders nothing itself (one rank alone renders every tile).

use super::wire::{TAG_PIXELS, TAG_TILE};
use super::{place, Cluster, Share};
use crate::image::Image;
use crate::render::{Region, RenderError, RenderParams};
use crate::tf::TransferFunction;
use crate::volume::Volume;
use mpi::traits::*;
use std::time::Instant;

impl Cluster {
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

    /// Dynamic mode: rank 0 hands out tiles; the workers render them.
    pub(super) fn render_dynamic(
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
}

//! The CPU backend's SPEC 10–12 frames: the column march for projections
//! along an axis, an axis view's crop box by the axis march between the
//! cells the box cuts, and the per-ray march for everything else.

use super::{assemble, march, oblique, project, rays, scalar, tiles_of, CpuBackend, ObliqueKey, OBLIQUE_TILE};
use crate::image::Image;
use crate::render::{
    Blend, Cuts, Frame, Normalise, RaySetup, Region, RenderError, RenderParams, Setup, Stats, ViewGeometry,
};
use crate::tf::TransferFunction;
use crate::volume::Volume;
use std::time::Instant;

impl CpuBackend {
    /// The per-ray march (SPEC 10–12) over `region`'s tiles.
    pub(super) fn render_rays(
        &mut self,
        vol: &Volume,
        tf: &TransferFunction,
        p: &RenderParams,
        r: &crate::render::RaySetup,
        region: Region,
        start: Instant,
    ) -> Result<Frame, RenderError> {
        let (lo, hi) = p.lo_hi(vol);
        let pool = self.pool(p.threads)?;
        let part = p.rays_part(vol, r)?;
        let norm = Normalise { lo, hi };
        // A projection along an axis: the column march.
        let axis = crate::render::camera::axis_equivalent(&r.o).filter(|_| p.cells.is_none() && p.slab.is_none());
        if let Some(view) = axis {
            let geo = crate::render::ViewGeometry::new(view, vol.dims(), vol.spacing());
            let map = scalar::ScalarMap::new(norm, vol.scaling());
            if let Some(job) = project::ProjectJob::new(r, geo, tf, map, p.oversample, p.partial) {
                // Whole rows: the slices' rows are read contiguously.
                let tiles = tiles_of(region, (region.width, 2));
                let setup = start.elapsed().as_secs_f64();
                let done = march((&pool, self.isa), vol, region, &tiles, &job);
                let cells = r.o.slices().saturating_sub(1);
                return Ok(assemble(region, done, cells, p.oversample, r.image_size(), (start, setup)));
            }
        }
        if let (Some(view), Some(crop), true) =
            (axis, r.cuts.crop, r.cuts.planes.is_empty() && r.blend == Blend::Composite)
        {
            let geo = ViewGeometry::new(view, vol.dims(), vol.spacing());
            return self.render_axis_crop(vol, tf, p, r, (geo, crop), region, start);
        }
        if oblique::marches_in_order(r) && p.cells.is_none() && p.slab.is_none() {
            return self.render_in_order(vol, tf, p, r, region, start);
        }
        let job = self.rays_job(vol, tf, p, r, part)?;
        let tiles = tiles_of(region, OBLIQUE_TILE);
        let setup = start.elapsed().as_secs_f64();
        let done = march((&pool, self.isa), vol, region, &tiles, &job);
        let cells = part.1 .1 - part.1 .0;
        Ok(assemble(region, done, cells, p.oversample, r.image_size(), (start, setup)))
    }

    /// An axis view's composite through a crop box: the axis march over the
    /// box's rays and the cells it keeps whole, the per-ray march over the
    /// one or two cells it cuts through, composited front to back per
    /// pixel (`I = I_a + T_a·I_b`, `T = T_a·T_b`). That is one march's
    /// image within float32 rounding; with early termination a ray may go
    /// on a little past where one march stops it (SPEC 9's `1e-4·max|C|`).
    #[allow(clippy::too_many_arguments)]
    fn render_axis_crop(
        &mut self,
        vol: &Volume,
        tf: &TransferFunction,
        p: &RenderParams,
        r: &RaySetup,
        (geo, crop): (ViewGeometry, [[f64; 2]; 3]),
        region: Region,
        start: Instant,
    ) -> Result<Frame, RenderError> {
        let n = p.oversample;
        let cut = project::AxisCut::of(&geo, crop, n);
        let (c0, c1, r0, r1) = cut.rect;
        let (x0, x1) = (region.x.max(c0), (region.x + region.width).min(c1));
        let (y0, y1) = (region.y.max(r0), (region.y + region.height).min(r1));
        let mut image = Image::new(region.width, region.height);
        let mut stats = Stats::default();
        let cells = geo.depth.len.saturating_sub(1);
        if x0 < x1 && y0 < y1 {
            let sub = Region { x: x0, y: y0, width: x1 - x0, height: y1 - y0 };
            let pool = self.pool(p.threads)?;
            // The parts in view order: the cut cells in front, the whole
            // cells, the cut cells behind.
            let mut parts: Vec<Vec<[f32; 4]>> = vec![];
            let cut_cell = |be: &mut CpuBackend, k: usize, stats: &mut Stats| {
                let lattice_cell = if geo.depth.stride > 0 { k } else { cells - 1 - k };
                let job = be.rays_job(vol, tf, p, r, (0, (lattice_cell, lattice_cell + 1)))?;
                let (img, skipped) = march((&pool, be.isa), vol, sub, &tiles_of(sub, OBLIQUE_TILE), &job);
                stats.cells_skipped += skipped;
                Ok::<_, RenderError>(img.pixels)
            };
            let (front, back): (Vec<_>, Vec<_>) =
                cut.cut.iter().partition(|c| cut.whole.0 >= cut.whole.1 || c.0 < cut.whole.0);
            for &&(k, ..) in &front {
                parts.push(cut_cell(self, k, &mut stats)?);
            }
            if cut.whole.0 < cut.whole.1 {
                let q = RenderParams { cuts: Cuts::default(), region: Some(sub), cells: Some(cut.whole), ..p.clone() };
                let f = self.render_prepared(vol, tf, &q, &Setup::Axis(geo))?;
                stats.cells_skipped += f.stats.cells_skipped;
                parts.push(f.image.pixels);
            }
            for &&(k, ..) in &back {
                parts.push(cut_cell(self, k, &mut stats)?);
            }
            for (q, px) in (0..sub.width * sub.height).map(|q| (q, (q / sub.width, q % sub.width))) {
                let (mut acc, mut t) = ([0.0f32; 3], 1.0f32);
                for part in &parts {
                    let c = part[q];
                    for (a, x) in acc.iter_mut().zip(&c[..3]) {
                        *a = t.mul_add(*x, *a);
                    }
                    t *= 1.0 - c[3];
                }
                let (row, col) = (px.0 + y0 - region.y, px.1 + x0 - region.x);
                image.pixels[row * region.width + col] = [acc[0], acc[1], acc[2], 1.0 - t];
            }
        }
        let (w, h) = r.image_size();
        stats.samples = (cells * n * region.width * region.height) as u64;
        stats.seconds = start.elapsed().as_secs_f64();
        Ok(Frame { image, region, full_width: w, full_height: h, stats, profile: None })
    }

    /// A per-ray view whose rays all cross the planes in order from the
    /// first: the oblique march with each ray's own crossings, `L`, light
    /// and cuts ([`oblique::marches_in_order`]).
    fn render_in_order(
        &mut self,
        vol: &Volume,
        tf: &TransferFunction,
        p: &RenderParams,
        r: &RaySetup,
        region: Region,
        start: Instant,
    ) -> Result<Frame, RenderError> {
        let (lo, hi) = p.lo_hi(vol);
        let (bricks, key, cached) = self.oblique_inputs(vol, tf, p)?;
        let pool = self.pool(p.threads)?;
        super::check_sample_buffers(p.oversample, OBLIQUE_TILE.0 * OBLIQUE_TILE.1, pool.current_num_threads())?;
        let norm = Normalise { lo, hi };
        let job = pool.install(|| oblique::ObliqueJob::per_ray(vol, tf, p, r, norm, bricks.as_deref(), cached));
        self.oblique_tables = Some((key, job.tables()));
        let tiles = tiles_of(region, OBLIQUE_TILE);
        let setup = start.elapsed().as_secs_f64();
        let done = march((&pool, self.isa), vol, region, &tiles, &job);
        let cells = r.o.slices().saturating_sub(1);
        Ok(assemble(region, done, cells, p.oversample, r.image_size(), (start, setup)))
    }

    /// The per-ray march's job, with the runs table kept from the last
    /// frame of the same volume, TF and normalisation (a 16-bit volume's is
    /// 65536 exact TF tests).
    fn rays_job<'a>(
        &mut self,
        vol: &Volume,
        tf: &'a TransferFunction,
        p: &RenderParams,
        r: &'a RaySetup,
        part: crate::render::LatticePart,
    ) -> Result<rays::RaysJob<'a>, RenderError> {
        let (lo, hi) = p.lo_hi(vol);
        let key = ObliqueKey::of(vol, tf, p);
        let cached = self.rays_runs.as_ref().filter(|(k, _)| *k == key).map(|(_, t)| t.clone());
        let pool = self.pool(p.threads)?;
        let job = pool.install(|| rays::RaysJob::new(vol, tf, p, r, part, Normalise { lo, hi }, cached));
        if let Some(runs) = job.runs() {
            self.rays_runs = Some((key, runs));
        }
        Ok(job)
    }
}

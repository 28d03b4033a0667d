//! The paper's Figure 1 phantom: a spherical shell holding a tilted bar,
//! made asymmetric so that a flipped or transposed image cannot pass for the
//! right one (`data/README.md`, "Synthetic: the paper's Figure 1 phantom").
//!
//! The size unit `D` is the smallest of the three dims (256 for 256³). With
//! that reading the generator reproduces both `data/phantom_256x256x256_uint8.raw`
//! and the conformance volume `phantom_40x36x32_u8.raw` bit for bit.

use super::{Volume, Voxels};
use rayon::prelude::*;

/// Shell value (the blue, faint part of the Figure 1 TF).
const SHELL_VALUE: f64 = 100.0;
/// Bar value (the orange, denser part).
const BAR_VALUE: f64 = 200.0;

/// The scene's geometry in voxel units, derived once from the dims.
struct Scene {
    centre: [f64; 3],
    /// Radius of the shell's mid-surface.
    shell_mid: f64,
    /// Half the shell's thickness.
    shell_half: f64,
    bar_centre: [f64; 3],
    bar_half: [f64; 3],
    /// Bar frame to world: `Rz(30°)·Ry(15°)` (rotate about z, then about
    /// the rotated y axis). Its transpose maps world offsets into the bar's
    /// frame.
    bar_rot: [[f64; 3]; 3],
}

impl Scene {
    fn new(dims: [usize; 3]) -> Scene {
        let d = dims.iter().copied().min().unwrap_or(0) as f64;
        let centre = dims.map(|n| (n as f64 - 1.0) / 2.0);
        let outer = 0.45 * d;
        let thickness = 0.06 * d;
        let offset = [0.06 * d, -0.04 * d, 0.03 * d];
        let (z, y) = (30f64.to_radians(), 15f64.to_radians());
        let rz = [[z.cos(), -z.sin(), 0.0], [z.sin(), z.cos(), 0.0], [0.0, 0.0, 1.0]];
        let ry = [[y.cos(), 0.0, y.sin()], [0.0, 1.0, 0.0], [-y.sin(), 0.0, y.cos()]];
        Scene {
            centre,
            shell_mid: outer - thickness / 2.0,
            shell_half: thickness / 2.0,
            bar_centre: [centre[0] + offset[0], centre[1] + offset[1], centre[2] + offset[2]],
            bar_half: [0.55 * d / 2.0, 0.12 * d / 2.0, 0.08 * d / 2.0],
            bar_rot: mat_mul(rz, ry),
        }
    }

    /// Signed distance to the shell (negative inside the material).
    fn shell_sd(&self, p: [f64; 3]) -> f64 {
        let q = sub(p, self.centre);
        let r = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]).sqrt();
        (r - self.shell_mid).abs() - self.shell_half
    }

    /// Exact signed distance to the bar, in the bar's own frame.
    fn bar_sd(&self, p: [f64; 3]) -> f64 {
        let w = sub(p, self.bar_centre);
        let m = &self.bar_rot;
        let mut q = [0.0; 3];
        for (i, qi) in q.iter_mut().enumerate() {
            let local = m[0][i] * w[0] + m[1][i] * w[1] + m[2][i] * w[2];
            *qi = local.abs() - self.bar_half[i];
        }
        let outside = q.iter().map(|v| v.max(0.0).powi(2)).sum::<f64>().sqrt();
        let inside = q[0].max(q[1]).max(q[2]).min(0.0);
        outside + inside
    }

    /// The voxel value at lattice point `p`: each shape anti-aliased over one
    /// voxel, the larger contribution wins.
    fn value(&self, p: [f64; 3]) -> u8 {
        let shell = (0.5 - self.shell_sd(p)).clamp(0.0, 1.0);
        let bar = (0.5 - self.bar_sd(p)).clamp(0.0, 1.0);
        (SHELL_VALUE * shell).max(BAR_VALUE * bar).round() as u8
    }
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn mat_mul(a: [[f64; 3]; 3], b: [[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut m = [[0.0; 3]; 3];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    m
}

/// Generates the Figure 1 phantom (u8, unit spacing) at `dims`, with the
/// size unit `D = min(X, Y, Z)`. Slices are computed in parallel.
///
/// # Panics
/// When a dimension is zero (the volume would be empty).
pub fn figure1(dims: [usize; 3]) -> Volume {
    let [nx, ny, nz] = dims;
    assert!(nx > 0 && ny > 0 && nz > 0, "phantom dims must be at least 1, got {nx}x{ny}x{nz}");
    let scene = Scene::new(dims);
    let mut voxels = vec![0u8; nx * ny * nz];
    voxels.par_chunks_mut(nx * ny).enumerate().for_each(|(z, slice)| {
        for (y, row) in slice.chunks_mut(nx).enumerate() {
            for (x, v) in row.iter_mut().enumerate() {
                *v = scene.value([x as f64, y as f64, z as f64]);
            }
        }
    });
    Volume::new(dims, [1.0; 3], Voxels::U8(voxels)).expect("phantom dims and voxel count agree")
}

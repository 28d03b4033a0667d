//! The TF segment grid the shaders look segments up in (`glsl/lib/tf.glsl`),
//! built here and mirrored by [`TfGrid::segment`]: `[0, 1]` cut into `G`
//! cells (`G` a power of two, so `s·G` is exact in float32); cell `g` holds
//! the last point whose own cell is below `g` (-1: none). A point's cell is
//! monotone in its position, so that point lies below every `s` of cell
//! `g`, and the search steps on from it past the points of cell `g` only:
//! the same index as a search over every point (the last point with
//! position `<= s`), at steps (equal positions) and on points too.

/// Fewest grid cells.
const MIN_CELLS: usize = 64;
/// Most grid cells (a TF with more points steps a little further).
const MAX_CELLS: usize = 4096;

/// The cell of `s` among `g` cells: the same float32 operations as
/// `tf_cell` in `glsl/lib/tf.glsl`.
fn cell(s: f32, g: usize) -> usize {
    let x = (s * g as f32).clamp(0.0, (g - 1) as f32);
    (x as usize).min(g - 1)
}

/// The segment grid of a TF's float32 positions (sorted, as a TF's are).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TfGrid {
    /// Per cell, the first candidate: the last point whose cell is below
    /// this one (-1: none).
    pub start: Vec<i32>,
}

impl TfGrid {
    /// Cells of the grid of `points` points.
    pub fn cells_for(points: usize) -> usize {
        (2 * points).next_power_of_two().clamp(MIN_CELLS, MAX_CELLS)
    }

    /// The grid of `positions`: at least two cells a point, a power of two.
    pub fn new(positions: &[f32]) -> TfGrid {
        let g = TfGrid::cells_for(positions.len());
        let mut start = vec![-1i32; g];
        let mut k = 0usize;
        for (c, entry) in start.iter_mut().enumerate() {
            while k < positions.len() && cell(positions[k], g) < c {
                k += 1;
            }
            *entry = k as i32 - 1;
        }
        TfGrid { start }
    }

    /// The last point with position `<= s` (-1: none), by the grid and a
    /// few steps: what `tf_segment` in `glsl/lib/tf.glsl` computes.
    pub fn segment(&self, positions: &[f32], s: f32) -> i32 {
        let mut i = self.start[cell(s, self.start.len())];
        while ((i + 1) as usize) < positions.len() && positions[(i + 1) as usize] <= s {
            i += 1;
        }
        i
    }
}

/// The last point with position `<= s` by a search over every point (the
/// reference [`TfGrid::segment`] must match).
pub fn segment_by_search(positions: &[f32], s: f32) -> i32 {
    positions.partition_point(|&p| p <= s) as i32 - 1
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_grid_gives_the_searched_segment_at_points_steps_and_between() {
        let sets: [&[f32]; 5] = [
            &[0.0, 1.0],
            &[0.0, 0.25, 0.25, 0.5, 0.5, 0.5, 1.0],
            &[0.1, 0.1000001, 0.3, 0.9],
            &[0.5],
            &[0.0, 0.015625, 0.03125, 0.03125, 0.046875, 0.999, 1.0, 1.0],
        ];
        let many: Vec<f32> = (0..300).map(|i| (i as f32 / 299.0).powi(2)).collect();
        for pos in sets.iter().copied().chain([&many[..]]) {
            let grid = TfGrid::new(pos);
            let mut probes: Vec<f32> = (0..=2000).map(|i| i as f32 / 2000.0).collect();
            for &p in pos {
                probes.extend([p, f32::from_bits(p.to_bits().saturating_sub(1)), f32::from_bits(p.to_bits() + 1)]);
            }
            for s in probes.into_iter().filter(|s| (0.0..=1.0).contains(s)) {
                assert_eq!(grid.segment(pos, s), segment_by_search(pos, s), "{pos:?} at {s}");
            }
        }
    }
}

//! The six axis-aligned views and their integer-stride geometry (SPEC 3's
//! table of image axes): the fast path every backend keeps for axis views.

use std::fmt;
use std::str::FromStr;

/// The six axis-aligned views (SPEC 3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum View {
    /// Looking along +z.
    PosZ,
    /// Looking along -z.
    NegZ,
    /// Looking along +x.
    PosX,
    /// Looking along -x.
    NegX,
    /// Looking along +y.
    PosY,
    /// Looking along -y.
    NegY,
}

impl View {
    /// Every view.
    pub const ALL: [View; 6] = [View::PosZ, View::NegZ, View::PosX, View::NegX, View::PosY, View::NegY];

    /// The CLI name (`+z`, `-x`, ...).
    pub fn name(self) -> &'static str {
        match self {
            View::PosZ => "+z",
            View::NegZ => "-z",
            View::PosX => "+x",
            View::NegX => "-x",
            View::PosY => "+y",
            View::NegY => "-y",
        }
    }

    /// The principal (depth) axis: 0 = x, 1 = y, 2 = z.
    pub fn axis(self) -> usize {
        match self {
            View::PosX | View::NegX => 0,
            View::PosY | View::NegY => 1,
            View::PosZ | View::NegZ => 2,
        }
    }

    /// True when the view looks along the positive axis.
    pub fn positive(self) -> bool {
        matches!(self, View::PosX | View::PosY | View::PosZ)
    }

    /// Image column and row axes, and whether the column runs backwards
    /// (SPEC 3's table: column × row = view direction).
    fn image_axes(self) -> (usize, bool, usize) {
        match self {
            View::PosZ => (0, false, 1),
            View::NegZ => (0, true, 1),
            View::PosX => (1, false, 2),
            View::NegX => (1, true, 2),
            View::PosY => (2, false, 0),
            View::NegY => (2, true, 0),
        }
    }
}

impl fmt::Display for View {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for View {
    type Err = String;
    fn from_str(s: &str) -> Result<View, String> {
        View::ALL
            .into_iter()
            .find(|v| v.name() == s)
            .ok_or_else(|| format!("unknown view '{s}': use +z, -z, +x, -x, +y or -y"))
    }
}

/// One image axis or the depth axis mapped onto the volume.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AxisMap {
    /// Which volume axis.
    pub axis: usize,
    /// Number of lattice points along it.
    pub len: usize,
    /// Signed stride in voxels per step along the image / depth index.
    pub stride: isize,
    /// Physical spacing of the volume axis.
    pub spacing: f64,
}

/// Index arithmetic mapping (column, row, slice-in-view-order) onto the
/// volume: `voxel = origin + col·col.stride + row·row.stride + m·depth.stride`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ViewGeometry {
    /// Image columns (left to right).
    pub col: AxisMap,
    /// Image rows (top to bottom).
    pub row: AxisMap,
    /// Slices from the viewer (m = 0 nearest).
    pub depth: AxisMap,
    /// Linear index of (0, 0, 0) in view coordinates.
    pub origin: isize,
}

impl ViewGeometry {
    /// The geometry of `view` for a volume of `dims` and `spacing`.
    pub fn new(view: View, dims: [usize; 3], spacing: [f64; 3]) -> ViewGeometry {
        let strides = [1isize, dims[0] as isize, (dims[0] * dims[1]) as isize];
        let (ca, crev, ra) = view.image_axes();
        let da = view.axis();
        let mut origin = 0isize;
        let mut map = |axis: usize, reverse: bool| {
            let len = dims[axis];
            let mut stride = strides[axis];
            if reverse {
                origin += (len as isize - 1) * stride;
                stride = -stride;
            }
            AxisMap { axis, len, stride, spacing: spacing[axis] }
        };
        let col = map(ca, crev);
        let row = map(ra, false);
        let depth = map(da, !view.positive());
        ViewGeometry { col, row, depth, origin }
    }

    /// Image width × height.
    pub fn image_size(&self) -> (usize, usize) {
        (self.col.len, self.row.len)
    }

    /// Linear voxel index of view coordinates.
    #[inline]
    pub fn voxel(&self, col: usize, row: usize, m: usize) -> usize {
        (self.origin + col as isize * self.col.stride + row as isize * self.row.stride + m as isize * self.depth.stride)
            as usize
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn views_follow_spec_table() {
        let dims = [4, 3, 2];
        let idx = |x: usize, y: usize, z: usize| x + 4 * (y + 3 * z);
        let g = ViewGeometry::new(View::PosZ, dims, [1.0; 3]);
        assert_eq!(g.image_size(), (4, 3));
        assert_eq!(g.voxel(1, 2, 1), idx(1, 2, 1));
        let g = ViewGeometry::new(View::NegZ, dims, [1.0; 3]);
        assert_eq!(g.voxel(0, 0, 0), idx(3, 0, 1));
        let g = ViewGeometry::new(View::PosX, dims, [1.0; 3]);
        assert_eq!(g.image_size(), (3, 2));
        assert_eq!(g.voxel(2, 1, 3), idx(3, 2, 1));
        let g = ViewGeometry::new(View::NegX, dims, [1.0; 3]);
        assert_eq!(g.voxel(0, 0, 0), idx(3, 2, 0));
        let g = ViewGeometry::new(View::PosY, dims, [1.0; 3]);
        assert_eq!(g.image_size(), (2, 4));
        assert_eq!(g.voxel(1, 3, 2), idx(3, 2, 1));
        let g = ViewGeometry::new(View::NegY, dims, [1.0; 3]);
        assert_eq!(g.voxel(0, 0, 0), idx(0, 2, 1));
    }

    #[test]
    fn view_names_round_trip() {
        for v in View::ALL {
            assert_eq!(v.name().parse::<View>().unwrap(), v);
        }
    }
}

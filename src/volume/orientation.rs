//! A volume's place in the patient: the index-to-RAS+ transform (NIfTI's
//! convention: x grows from the patient's left to Right, y from posterior
//! to Anterior, z from inferior to Superior), its axis codes, and the
//! conversion the loaders need (DICOM, NRRD and MetaImage speak LPS).

use glam::{DMat3, DMat4, DVec3, DVec4};

/// An affine map from lattice index `(i, j, k)` to RAS+ millimetres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transform {
    /// Column-major 4×4 (glam); the last row is `0 0 0 1`.
    pub m: DMat4,
}

impl Transform {
    /// From a linear part whose columns are the index axes' steps (RAS+,
    /// physical length = spacing) and the position of index (0, 0, 0).
    pub fn from_columns(cols: [DVec3; 3], origin: DVec3) -> Transform {
        Transform {
            m: DMat4::from_cols(cols[0].extend(0.0), cols[1].extend(0.0), cols[2].extend(0.0), origin.extend(1.0)),
        }
    }

    /// From LPS columns and origin (DICOM, NRRD `left-posterior-superior`,
    /// MetaImage): x and y flip sign.
    pub fn from_lps_columns(cols: [DVec3; 3], origin: DVec3) -> Transform {
        let f = |v: DVec3| DVec3::new(-v.x, -v.y, v.z);
        Transform::from_columns(cols.map(f), f(origin))
    }

    /// Axis-aligned RAS+ with the given spacing (what NIfTI means by pixdim
    /// alone).
    pub fn scaled(spacing: [f64; 3]) -> Transform {
        Transform::from_columns([DVec3::X * spacing[0], DVec3::Y * spacing[1], DVec3::Z * spacing[2]], DVec3::ZERO)
    }

    /// From a row-major 4×4 (how `info` prints it and NIfTI's srow stores
    /// it).
    pub fn from_rows(r: [[f64; 4]; 4]) -> Transform {
        Transform { m: DMat4::from_cols_array_2d(&r).transpose() }
    }

    /// Row-major 4×4.
    pub fn rows(&self) -> [[f64; 4]; 4] {
        self.m.transpose().to_cols_array_2d()
    }

    /// The linear part (columns: the index axes in RAS+ mm).
    pub fn linear(&self) -> DMat3 {
        DMat3::from_mat4(self.m)
    }

    /// True when every entry is finite and the linear part is invertible.
    pub fn is_valid(&self) -> bool {
        self.m.is_finite() && self.linear().determinant().abs() > 1e-12 * self.scale().powi(3)
    }

    /// The largest column length (for relative tests).
    fn scale(&self) -> f64 {
        let l = self.linear();
        l.x_axis.length().max(l.y_axis.length()).max(l.z_axis.length()).max(f64::MIN_POSITIVE)
    }

    /// The lengths of the index axes' steps: the physical spacing the
    /// transform implies.
    pub fn spacing(&self) -> [f64; 3] {
        let l = self.linear();
        [l.x_axis.length(), l.y_axis.length(), l.z_axis.length()]
    }

    /// True when index space is left-handed against RAS+ (a mirror).
    pub fn is_left_handed(&self) -> bool {
        self.linear().determinant() < 0.0
    }

    /// The same transform for a volume whose index `k` along `axis` starts
    /// at `lo` (a crop).
    pub fn shifted(&self, axis: usize, lo: usize) -> Transform {
        let mut idx = DVec4::new(0.0, 0.0, 0.0, 1.0);
        idx[axis] = lo as f64;
        let mut m = self.m;
        m.w_axis = self.m * idx;
        Transform { m }
    }

    /// The same directions with each index axis's step rescaled to
    /// `spacing` (a user's `--spacing`).
    pub fn with_spacing(&self, spacing: [f64; 3]) -> Transform {
        let l = self.linear();
        let cols = [l.x_axis, l.y_axis, l.z_axis];
        let mut m = self.m;
        for (a, c) in cols.iter().enumerate() {
            let len = c.length();
            let c = if len > 0.0 { *c * (spacing[a] / len) } else { *c };
            *m.col_mut(a) = c.extend(0.0);
        }
        Transform { m }
    }

    /// nibabel's `aff2axcodes`: for each index axis, the anatomical
    /// direction it points to most (`R`/`L`, `A`/`P`, `S`/`I`), each
    /// anatomical axis used once (the greedy assignment of nibabel's
    /// `io_orientation`).
    pub fn axcodes(&self) -> [char; 3] {
        let l = self.linear();
        // Directions only: normalise the columns first, as nibabel does.
        let cols = [l.x_axis, l.y_axis, l.z_axis].map(|c| c.normalize_or_zero());
        let mut used = [false; 3];
        let mut out = ['?'; 3];
        // Take the strongest remaining (index axis, anatomical axis) pair.
        let mut done = [false; 3];
        for _ in 0..3 {
            let mut best = (0.0, 0, 0);
            for (i, c) in cols.iter().enumerate() {
                for r in 0..3 {
                    if !done[i] && !used[r] && c[r].abs() > best.0 {
                        best = (c[r].abs(), i, r);
                    }
                }
            }
            let (w, i, r) = best;
            if w == 0.0 {
                break;
            }
            done[i] = true;
            used[r] = true;
            let pos = cols[i][r] > 0.0;
            out[i] = match (r, pos) {
                (0, true) => 'R',
                (0, false) => 'L',
                (1, true) => 'A',
                (1, false) => 'P',
                (2, true) => 'S',
                _ => 'I',
            };
        }
        out
    }

    /// [`Transform::axcodes`] as a string (`RAS`, `LPS`, ...).
    pub fn code(&self) -> String {
        self.axcodes().iter().collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_of_common_orientations() {
        assert_eq!(Transform::scaled([1.0, 2.0, 3.0]).code(), "RAS");
        let lps = Transform::from_lps_columns([DVec3::X, DVec3::Y, DVec3::Z], DVec3::ZERO);
        assert_eq!(lps.code(), "LPS");
        assert!(!lps.is_left_handed());
        // A sagittal stack: i → A, j → I (rows down), k → R.
        let sag = Transform::from_columns([DVec3::Y, -DVec3::Z, DVec3::X], DVec3::ZERO);
        assert_eq!(sag.code(), "AIR");
        // Oblique columns go to their strongest axis.
        let obl = Transform::from_columns(
            [DVec3::new(0.9, 0.1, 0.0), DVec3::new(-0.1, 0.9, 0.2), DVec3::new(0.0, -0.2, 0.9)],
            DVec3::ZERO,
        );
        assert_eq!(obl.code(), "RAS");
        let mirrored = Transform::from_columns([-DVec3::X, DVec3::Y, DVec3::Z], DVec3::ZERO);
        assert!(mirrored.is_left_handed());
        assert_eq!(mirrored.code(), "LAS");
    }

    #[test]
    fn crop_and_spacing_keep_positions() {
        let t = Transform::from_rows([
            [0.0, 0.0, 2.0, 5.0],
            [1.5, 0.0, 0.0, -3.0],
            [0.0, -1.0, 0.0, 7.0],
            [0.0, 0.0, 0.0, 1.0],
        ]);
        let c = t.shifted(2, 4);
        let p = t.m * DVec4::new(1.0, 2.0, 7.0, 1.0);
        let q = c.m * DVec4::new(1.0, 2.0, 3.0, 1.0);
        assert!((p - q).length() < 1e-12);
        assert_eq!(t.spacing(), [1.5, 1.0, 2.0]);
        let s = t.with_spacing([3.0, 1.0, 1.0]);
        assert_eq!(s.spacing(), [3.0, 1.0, 1.0]);
        assert_eq!(s.code(), t.code());
        assert_eq!(Transform::from_rows(t.rows()), t);
    }
}

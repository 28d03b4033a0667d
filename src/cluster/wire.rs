//! A volume on the wire (its layout, spacing, type and scaling as ten
//! numbers, then its bytes) and the tags of the ranks' messages.

use crate::render::RenderError;
use crate::volume::{DType, Scaling, Volume, Voxels};

/// A volume's layout, spacing, type and scaling as ten numbers.
pub(super) fn header_of(v: &Volume) -> [f64; 10] {
    let (d, s) = (v.dims(), v.spacing());
    let code = DTYPES.iter().position(|t| *t == v.dtype()).unwrap_or(0);
    let sc = v.scaling();
    [
        d[0] as f64,
        d[1] as f64,
        d[2] as f64,
        s[0],
        s[1],
        s[2],
        code as f64,
        sc.is_some() as u8 as f64,
        sc.map(|x| f64::from(x.slope)).unwrap_or(1.0),
        sc.map(|x| f64::from(x.inter)).unwrap_or(0.0),
    ]
}

/// The stored types by [`header_of`]'s code.
const DTYPES: [DType; 4] = [DType::U8, DType::U16, DType::I16, DType::F32];

/// Bytes of the voxels a header describes.
pub(super) fn header_bytes(head: &[f64; 10]) -> usize {
    let dtype = DTYPES[(head[6] as usize).min(3)];
    (head[0] as usize) * (head[1] as usize) * (head[2] as usize) * dtype.size()
}

/// The volume of a header and its bytes.
pub(super) fn volume_of(head: &[f64; 10], bytes: Vec<u8>) -> Result<Volume, RenderError> {
    let dims = [head[0] as usize, head[1] as usize, head[2] as usize];
    let dtype = DTYPES[(head[6] as usize).min(3)];
    let voxels = Voxels::from_le_bytes(dtype, &bytes)
        .ok_or_else(|| RenderError::Cluster("the sent volume's bytes do not match its type".into()))?;
    drop(bytes);
    let scaling = (head[7] != 0.0).then_some(Scaling { slope: head[8] as f32, inter: head[9] as f32 });
    Volume::new(dims, [head[3], head[4], head[5]], voxels)
        .and_then(|v| v.try_with_scaling(scaling))
        .map_err(|e| RenderError::Cluster(format!("the sent volume: {e}")))
}

/// Tags of the dynamic mode's messages.
pub(super) const TAG_TILE: i32 = 1;
pub(super) const TAG_PIXELS: i32 = 2;
pub(super) const TAG_SLAB: i32 = 3;
pub(super) const TAG_BLOCK: i32 = 4;

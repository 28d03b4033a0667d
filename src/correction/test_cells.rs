//! Cells of opacities the correction's tests share: random ones at several
//! scales and the edge cases.

/// A small deterministic generator (no dependency needed).
pub(super) fn lcg(state: &mut u64) -> f64 {
    *state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    (*state >> 11) as f64 / (1u64 << 53) as f64
}

/// `count` random cells of `n` opacities at four scales, then the edge
/// cases: homogeneous, tiny, an opaque entry, a transparent entry.
pub(super) fn cells(n: usize, count: usize) -> Vec<Vec<f64>> {
    let mut st = 42u64 + n as u64;
    let mut out = vec![];
    for i in 0..count {
        let scale = [1.0, 0.1, 0.01, 0.999][i % 4];
        out.push((0..n).map(|_| lcg(&mut st) * scale).collect());
    }
    // Edge cases: homogeneous, opaque entry, tiny, zero entry.
    out.push(vec![0.5; n]);
    out.push(vec![1e-6; n]);
    let mut v = vec![0.3; n];
    v[0] = 1.0;
    out.push(v);
    let mut v = vec![0.7; n];
    v[0] = 0.0;
    out.push(v);
    out
}

//! Transparent runs: per stored value, how far up the TF stays transparent,
//! so that the empty test of a cell (empty-space skipping) is one lookup.

/// Largest stored range whose transparent runs are precomputed.
pub const MAX_RUNS_SPAN: i32 = 4096;

/// Per stored value `v` in `lo..=hi`, the largest `h` such that the TF is
/// transparent over all of `[v, h]` (`v - 1` where it is not even at `v`),
/// given `empty(a, b)` for the stored range `[a, b]`. Transparency over
/// `[v, h]` implies it over `[v + 1, h]`, so one pointer sweeps the range:
/// O(range) evaluations. The empty test per cell is then one lookup.
pub fn transparent_runs(lo: i32, hi: i32, empty: impl Fn(f32, f32) -> bool) -> Vec<i32> {
    let mut runs = Vec::with_capacity((hi - lo + 1) as usize);
    let mut h = lo - 1;
    for v in lo..=hi {
        h = h.max(v - 1);
        while h < hi && empty(v as f32, (h + 1) as f32) {
            h += 1;
        }
        runs.push(h);
    }
    runs
}

/// The transparent runs of the stored range `[smin, smax]` (see
/// [`transparent_runs`]) where it is small enough, `empty(a, b)` telling
/// whether the TF is transparent over `[a, b]`.
pub fn zero_runs(smin: i32, smax: i32, empty: impl Fn(f32, f32) -> bool) -> Option<Vec<i32>> {
    (smax - smin <= MAX_RUNS_SPAN).then(|| transparent_runs(smin, smax, empty))
}

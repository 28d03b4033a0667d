//! The integer table's gather: each sample's RGBA entry (16 bytes, one
//! cache line per lookup) into four structure-of-arrays channels.
//!
//! LLVM does not vectorise the gather, and the scalar loop stores each
//! channel separately (four stores per sample). With AVX, eight entries
//! are loaded as they are and transposed in registers (eight shuffles)
//! into one vector per channel, so the loops that follow read plain
//! vectors. Both versions copy the same bits.

/// `out[c][i] = tab[q[i]][c]` for every `i < q.len()`; every index must lie
/// in the table.
#[inline(always)]
pub(super) fn gather_rgba(tab: &[[f32; 4]], q: &[u32], out: [&mut [f32]; 4]) {
    let [r, g, b, a] = out;
    let len = q.len();
    let (r, g, b, a) = (&mut r[..len], &mut g[..len], &mut b[..len], &mut a[..len]);
    let done = transposed(tab, q, [&mut *r, &mut *g, &mut *b, &mut *a]);
    for i in done..len {
        let c = tab[q[i] as usize];
        (r[i], g[i], b[i], a[i]) = (c[0], c[1], c[2], c[3]);
    }
}

/// The vectorised part of [`gather_rgba`]: whole groups of eight; returns
/// how many samples it did.
#[cfg(all(target_arch = "x86_64", target_feature = "avx"))]
#[inline(always)]
fn transposed(tab: &[[f32; 4]], q: &[u32], out: [&mut [f32]; 4]) -> usize {
    use safe_arch::{
        cast_to_m256_from_m256d, cast_to_m256d_from_m256, load_unaligned_m128, set_m128_m256, store_unaligned_m256,
        unpack_hi_m256, unpack_hi_m256d, unpack_lo_m256, unpack_lo_m256d,
    };
    let [r, g, b, a] = out;
    let (qs, _) = q.as_chunks::<8>();
    let (rs, _) = r.as_chunks_mut::<8>();
    let (gs, _) = g.as_chunks_mut::<8>();
    let (bs, _) = b.as_chunks_mut::<8>();
    let (as_, _) = a.as_chunks_mut::<8>();
    for ((((q, r), g), b), a) in qs.iter().zip(rs).zip(gs).zip(bs).zip(as_) {
        let e = |l: usize| load_unaligned_m128(&tab[q[l] as usize]);
        // Entries l and l + 4 in the low and high halves.
        let x0 = set_m128_m256(e(4), e(0));
        let x1 = set_m128_m256(e(5), e(1));
        let x2 = set_m128_m256(e(6), e(2));
        let x3 = set_m128_m256(e(7), e(3));
        // [r0 r1 g0 g1 | r4 r5 g4 g5], [b0 b1 a0 a1 | b4 b5 a4 a5], and
        // the same for entries 2, 3 | 6, 7.
        let t0 = cast_to_m256d_from_m256(unpack_lo_m256(x0, x1));
        let t1 = cast_to_m256d_from_m256(unpack_hi_m256(x0, x1));
        let t2 = cast_to_m256d_from_m256(unpack_lo_m256(x2, x3));
        let t3 = cast_to_m256d_from_m256(unpack_hi_m256(x2, x3));
        store_unaligned_m256(r, cast_to_m256_from_m256d(unpack_lo_m256d(t0, t2)));
        store_unaligned_m256(g, cast_to_m256_from_m256d(unpack_hi_m256d(t0, t2)));
        store_unaligned_m256(b, cast_to_m256_from_m256d(unpack_lo_m256d(t1, t3)));
        store_unaligned_m256(a, cast_to_m256_from_m256d(unpack_hi_m256d(t1, t3)));
    }
    qs.len() * 8
}

/// Without AVX the portable loop does everything.
#[cfg(not(all(target_arch = "x86_64", target_feature = "avx")))]
fn transposed(_: &[[f32; 4]], _: &[u32], _: [&mut [f32]; 4]) -> usize {
    0
}

/// `tab[q[i]][c] = from[c][i]` for every `i < q.len()`, the inverse of
/// [`gather_rgba`] (a repeated index takes its last lane); every index
/// must lie in the table.
#[inline(always)]
pub(super) fn scatter_rgba(tab: &mut [[f32; 4]], q: &[u32], from: [&[f32]; 4]) {
    let len = q.len();
    let [r, g, b, a] = from.map(|c| &c[..len]);
    let done = scattered(tab, q, [r, g, b, a]);
    for i in done..len {
        tab[q[i] as usize] = [r[i], g[i], b[i], a[i]];
    }
}

/// The vectorised part of [`scatter_rgba`]: whole groups of eight,
/// transposed in registers and stored an entry at a time, in lane order;
/// returns how many it did.
#[cfg(all(target_arch = "x86_64", target_feature = "avx"))]
#[inline(always)]
fn scattered(tab: &mut [[f32; 4]], q: &[u32], from: [&[f32]; 4]) -> usize {
    use safe_arch::{
        cast_to_m128_from_m256, cast_to_m256_from_m256d, cast_to_m256d_from_m256, extract_m128_from_m256,
        load_unaligned_m256, store_unaligned_m128, unpack_hi_m256, unpack_hi_m256d, unpack_lo_m256, unpack_lo_m256d,
    };
    let [r, g, b, a] = from;
    let (qs, _) = q.as_chunks::<8>();
    let (rs, _) = r.as_chunks::<8>();
    let (gs, _) = g.as_chunks::<8>();
    let (bs, _) = b.as_chunks::<8>();
    let (as_, _) = a.as_chunks::<8>();
    for ((((q, r), g), b), a) in qs.iter().zip(rs).zip(gs).zip(bs).zip(as_) {
        let (r, g, b, a) =
            (load_unaligned_m256(r), load_unaligned_m256(g), load_unaligned_m256(b), load_unaligned_m256(a));
        // [r0 g0 r1 g1 | r4 g4 r5 g5], [r2 g2 r3 g3 | r6 g6 r7 g7], and
        // the same for b and a.
        let t0 = cast_to_m256d_from_m256(unpack_lo_m256(r, g));
        let t1 = cast_to_m256d_from_m256(unpack_hi_m256(r, g));
        let t2 = cast_to_m256d_from_m256(unpack_lo_m256(b, a));
        let t3 = cast_to_m256d_from_m256(unpack_hi_m256(b, a));
        // Entries l and l + 4 in the low and high halves.
        let e = [
            cast_to_m256_from_m256d(unpack_lo_m256d(t0, t2)),
            cast_to_m256_from_m256d(unpack_hi_m256d(t0, t2)),
            cast_to_m256_from_m256d(unpack_lo_m256d(t1, t3)),
            cast_to_m256_from_m256d(unpack_hi_m256d(t1, t3)),
        ];
        for (l, x) in e.iter().enumerate() {
            store_unaligned_m128(&mut tab[q[l] as usize], cast_to_m128_from_m256(*x));
        }
        for (l, x) in e.iter().enumerate() {
            store_unaligned_m128(&mut tab[q[l + 4] as usize], extract_m128_from_m256::<1>(*x));
        }
    }
    qs.len() * 8
}

/// Without AVX the portable loop does everything.
#[cfg(not(all(target_arch = "x86_64", target_feature = "avx")))]
fn scattered(_: &mut [[f32; 4]], _: &[u32], _: [&[f32]; 4]) -> usize {
    0
}

/// Asks the cache for the line holding `x` ahead of its use (a hint: no
/// effect on results; nothing where the target has no prefetch).
#[inline(always)]
pub(super) fn prefetch<T>(x: &T) {
    #[cfg(all(target_arch = "x86_64", target_feature = "sse"))]
    safe_arch::prefetch_t0(x);
    #[cfg(not(all(target_arch = "x86_64", target_feature = "sse")))]
    let _ = x;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scatter_is_the_inverse_of_gather() {
        for len in [0usize, 3, 8, 13, 40] {
            // Distinct entries, in a scrambled order.
            let q: Vec<u32> = (0..len as u32).map(|i| (i * 7 + 3) % 41).collect();
            let from: [Vec<f32>; 4] = std::array::from_fn(|c| (0..len).map(|i| (i * 4 + c) as f32 + 0.5).collect());
            let mut tab = vec![[-1.0f32; 4]; 41];
            scatter_rgba(&mut tab, &q, [&from[0], &from[1], &from[2], &from[3]]);
            for (i, &e) in q.iter().enumerate() {
                assert_eq!(tab[e as usize], [0, 1, 2, 3].map(|c| from[c][i]), "len {len} lane {i}");
            }
            let untouched = tab.iter().enumerate().filter(|(e, _)| !q.contains(&(*e as u32)));
            assert!(untouched.clone().all(|(_, x)| *x == [-1.0; 4]), "len {len}");
            let mut back: [Vec<f32>; 4] = std::array::from_fn(|_| vec![0.0; len]);
            let [r, g, b, a] = &mut back;
            gather_rgba(&tab, &q, [r, g, b, a]);
            assert_eq!(back, from, "len {len}");
        }
    }

    #[test]
    fn the_transposed_gather_copies_every_entry_to_its_channels() {
        let tab: Vec<[f32; 4]> =
            (0..97).map(|i| [i as f32, -(i as f32), 0.5 * i as f32, 1.0 / (1 + i) as f32]).collect();
        for len in [0usize, 1, 7, 8, 9, 16, 23, 256] {
            let q: Vec<u32> = (0..len).map(|i| ((i * 37 + 11) % 97) as u32).collect();
            let mut ch = [vec![f32::NAN; len], vec![f32::NAN; len], vec![f32::NAN; len], vec![f32::NAN; len]];
            let [r, g, b, a] = &mut ch;
            gather_rgba(&tab, &q, [r, g, b, a]);
            for (i, &k) in q.iter().enumerate() {
                for c in 0..4 {
                    assert_eq!(ch[c][i].to_bits(), tab[k as usize][c].to_bits(), "len {len} ray {i} channel {c}");
                }
            }
        }
    }
}

//! Shading (SPEC 5): lattice gradients by central differences and two-sided
//! Blinn-Phong with a headlight.

/// Blinn-Phong coefficients.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Phong {
    /// Ambient.
    pub ka: f32,
    /// Diffuse.
    pub kd: f32,
    /// Specular.
    pub ks: f32,
    /// Specular exponent.
    pub shininess: f32,
}

impl Default for Phong {
    fn default() -> Phong {
        Phong { ka: 0.2, kd: 0.7, ks: 0.3, shininess: 20.0 }
    }
}

/// Below this gradient magnitude a sample counts as flat (SPEC 5).
pub const FLAT_GRADIENT: f32 = 1e-6;

/// One gradient component at a lattice point from its neighbours along one
/// axis: central difference inside, one-sided at a face, 0 on an axis of
/// length 1. `prev` / `next` are `None` outside the lattice. (`h + h` is
/// `2h` exactly.)
#[inline]
pub fn gradient_component<T>(prev: Option<T>, here: T, next: Option<T>, h: T) -> T
where
    T: Copy + Default + std::ops::Add<Output = T> + std::ops::Sub<Output = T> + std::ops::Div<Output = T>,
{
    match (prev, next) {
        (Some(p), Some(n)) => (n - p) / (h + h),
        (None, Some(n)) => (n - here) / h,
        (Some(p), None) => (here - p) / h,
        (None, None) => T::default(),
    }
}

/// f64 use of [`gradient_component`] (kept as a name for the reference).
#[inline]
pub fn gradient_component_f64(prev: Option<f64>, here: f64, next: Option<f64>, h: f64) -> f64 {
    gradient_component(prev, here, next, h)
}

/// `x^e`, exact repeated squaring for small integer `e` (the default 20),
/// else `powf`.
#[inline]
pub fn pow_shininess(x: f32, e: f32) -> f32 {
    if e == 20.0 {
        let x2 = x * x;
        let x4 = x2 * x2;
        let x16 = x4 * x4 * x4 * x4;
        x16 * x4
    } else {
        x.powf(e)
    }
}

/// Where `d^e` drops below this (2^-100), the specular term is taken as 0.
/// The term dropped is under `ks·2^-100`, far below a colour's last bit;
/// the powers of smaller `d` pass through subnormals, and on x86 every
/// operation on a subnormal costs a microcode assist (the engine at N = 5,
/// shaded, took 1.8× as long with them).
#[inline]
pub fn specular_cut(e: f32) -> f32 {
    if e == 20.0 {
        0.03125
    } else {
        (-100.0 / e).exp2()
    }
}

/// The specular power `d^e` ([`pow_shininess`]) above `cut`
/// ([`specular_cut`]), else 0; branch-free, and no power of a `d` below
/// `cut` is taken (a vectorised loop evaluates both sides).
#[inline(always)]
pub fn specular_power(d: f32, e: f32, cut: f32) -> f32 {
    let p = pow_shininess(d.max(cut), e);
    if d < cut {
        0.0
    } else {
        p
    }
}

/// Shades a colour given the interpolated gradient `g` and the light axis
/// component index: `|n·l| = |g_axis| / |g|` for a unit axis `l`.
#[inline]
pub fn shade_axis(rgb: [f32; 3], g: [f32; 3], axis: usize, ph: &Phong) -> [f32; 3] {
    let len = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
    if len < FLAT_GRADIENT {
        let f = ph.ka + ph.kd;
        return [rgb[0] * f, rgb[1] * f, rgb[2] * f];
    }
    let d = (g[axis].abs() / len).min(1.0);
    let diff = ph.ka + ph.kd * d;
    let spec = ph.ks * specular_power(d, ph.shininess, specular_cut(ph.shininess));
    [rgb[0] * diff + spec, rgb[1] * diff + spec, rgb[2] * diff + spec]
}

/// Blinn-Phong with the headlight along the unit vector `l` (oblique
/// views: `l = d`), f32, the order of the CPU kernel and `shade` in
/// `glsl/lib/shading.glsl`: `|n·l| = |fma(gx, lx, fma(gy, ly, gz·lz))| / |g|`.
#[inline]
pub fn shade_light(rgb: [f32; 3], g: [f32; 3], l: [f32; 3], ph: &Phong) -> [f32; 3] {
    let len = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
    if len < FLAT_GRADIENT {
        let f = ph.ka + ph.kd;
        return [rgb[0] * f, rgb[1] * f, rgb[2] * f];
    }
    let d = (g[0].mul_add(l[0], g[1].mul_add(l[1], g[2] * l[2])).abs() / len).min(1.0);
    let diff = ph.kd.mul_add(d, ph.ka);
    let spec = ph.ks * specular_power(d, ph.shininess, specular_cut(ph.shininess));
    [rgb[0].mul_add(diff, spec), rgb[1].mul_add(diff, spec), rgb[2].mul_add(diff, spec)]
}

/// f64 Blinn-Phong with a headlight along the unit vector `l`.
pub fn shade_f64(rgb: [f64; 3], g: [f64; 3], l: [f64; 3], ph: &Phong) -> [f64; 3] {
    let len = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
    if len < FLAT_GRADIENT as f64 {
        let f = (ph.ka + ph.kd) as f64;
        return [rgb[0] * f, rgb[1] * f, rgb[2] * f];
    }
    let d = ((g[0] * l[0] + g[1] * l[1] + g[2] * l[2]) / len).abs().min(1.0);
    let diff = ph.ka as f64 + ph.kd as f64 * d;
    let spec = ph.ks as f64 * d.powf(ph.shininess as f64);
    [rgb[0] * diff + spec, rgb[1] * diff + spec, rgb[2] * diff + spec]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gradient_differences() {
        assert_eq!(gradient_component(Some(1.0), 2.0, Some(5.0), 2.0), 1.0);
        assert_eq!(gradient_component(None, 2.0, Some(5.0), 1.0), 3.0);
        assert_eq!(gradient_component(Some(1.0), 2.0, None, 0.5), 2.0);
        assert_eq!(gradient_component(None, 2.0, None, 1.0), 0.0);
    }

    #[test]
    fn headlight_facing_gradient_gets_full_diffuse_and_specular() {
        let ph = Phong::default();
        let c = shade_axis([0.5, 0.5, 0.5], [0.0, 0.0, -3.0], 2, &ph);
        assert!((c[0] - (0.5 * 0.9 + 0.3)).abs() < 1e-6);
        // Perpendicular gradient: ambient only.
        let c = shade_axis([0.5, 0.5, 0.5], [2.0, 0.0, 0.0], 2, &ph);
        assert!((c[0] - 0.1).abs() < 1e-6);
        // Flat: ka + kd.
        let c = shade_axis([1.0, 0.0, 0.0], [0.0, 0.0, 0.0], 2, &ph);
        assert!((c[0] - 0.9).abs() < 1e-6 && c[1] == 0.0);
    }

    #[test]
    fn the_specular_power_is_never_subnormal_and_exact_above_the_cut() {
        for e in [20.0f32, 7.5, 64.0, 1.0] {
            let cut = specular_cut(e);
            assert!(cut.powf(e) >= 2f32.powi(-101), "e = {e}");
            for k in 0..=4000 {
                let d = k as f32 / 4000.0;
                let got = specular_power(d, e, cut);
                assert!(got == 0.0 || got.is_normal(), "e = {e}, d = {d}: {got}");
                if d >= cut {
                    assert_eq!(got.to_bits(), pow_shininess(d, e).to_bits());
                } else {
                    assert_eq!(got, 0.0);
                    assert!(f64::from(d).powf(f64::from(e)) < 2f64.powi(-99));
                }
            }
        }
    }

    #[test]
    fn f32_and_f64_shading_agree() {
        let ph = Phong::default();
        for g in [[0.3f32, -0.2, 0.5], [1.0, 1.0, 1.0], [0.0, 1e-3, -2e-3]] {
            let a = shade_axis([0.2, 0.6, 0.9], g, 2, &ph);
            let b = shade_f64([0.2, 0.6, 0.9], [g[0] as f64, g[1] as f64, g[2] as f64], [0.0, 0.0, 1.0], &ph);
            for c in 0..3 {
                assert!((a[c] as f64 - b[c]).abs() < 1e-6);
            }
        }
        assert!((pow_shininess(0.9, 20.0) - 0.9f32.powf(20.0)).abs() < 1e-6);
    }

    #[test]
    fn light_along_an_axis_is_the_axis_headlight_and_any_light_matches_f64() {
        let ph = Phong::default();
        let l = [0.36, -0.48, 0.8];
        for g in [[0.3f32, -0.2, 0.5], [1.0, 1.0, 1.0], [0.0, 1e-3, -2e-3], [0.0, 0.0, 0.0]] {
            let a = shade_light([0.2, 0.6, 0.9], g, [0.0, 0.0, 1.0], &ph);
            let b = shade_axis([0.2, 0.6, 0.9], g, 2, &ph);
            for c in 0..3 {
                assert!((a[c] - b[c]).abs() < 1e-6);
            }
            let a = shade_light([0.2, 0.6, 0.9], g, l.map(|x| x as f32), &ph);
            let b = shade_f64([0.2, 0.6, 0.9], g.map(|x| x as f64), l, &ph);
            for c in 0..3 {
                assert!((a[c] as f64 - b[c]).abs() < 1e-6);
            }
        }
    }
}

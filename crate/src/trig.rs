//! `sin`/`cos` and `atan2` for the passes over the samples: within about one ulp of the C
//! library's, several times faster, and the same natively and in WebAssembly.
//!
//! The passes call these once or more per sample: attitude conversion on reading (`sin_cos` of
//! half Euler angles), the interpolation of the attitude at `t + τ` (`atan2` of a relative
//! quaternion, then `sin_cos` of part of its angle) and every heading error (`atan2`). The C
//! library's versions are correctly rounded or nearly so over the whole range of `f64` and pay
//! for it; these use fdlibm's kernels on the ranges a log can produce and hand everything else
//! (huge, infinite or NaN arguments, zeros) to the standard library.
//!
//! - [`sin_cos`]: a Cody–Waite reduction by `π/2` to `[−π/4, π/4]`, then fdlibm's
//!   `__kernel_sin` / `__kernel_cos`; the standard library beyond `|x| = 1e6`.
//! - [`atan2`]: an octant reduction to `|t| ≤ tan(π/8)` in one division and without branches,
//!   then fdlibm's odd polynomial of `atan` to `t²³` (`s_atan.c`); the standard library when `x`
//!   or `y` is zero or not finite.
//!
//! Reference: Sun Microsystems' fdlibm 5.3 (`k_sin.c`, `k_cos.c`, `s_atan.c`, `e_atan2.c`), as
//! carried by musl and Rust's `libm`.

/// `sin` and `cos` of an angle in radians, to within about one ulp (see the module docs).
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    if !(x.abs() < 1e6) {
        return x.sin_cos();
    }
    const TWO_OVER_PI: f64 = std::f64::consts::FRAC_2_PI;
    const PIO2_1: f64 = 1.570_796_326_734_125_614_17e+00;
    const PIO2_1T: f64 = 6.077_100_506_506_192_249_32e-11;
    // Round to nearest without a library call: adding 1.5 · 2^52 leaves the integer part.
    const SHIFTER: f64 = 6_755_399_441_055_744.0;
    let n = (x * TWO_OVER_PI + SHIFTER) - SHIFTER;
    let r = (x - n * PIO2_1) - n * PIO2_1T;
    let z = r * r;
    // fdlibm __kernel_sin and __kernel_cos.
    const S1: f64 = -1.666_666_666_666_663_243_48e-01;
    const S2: f64 = 8.333_333_333_322_489_461_24e-03;
    const S3: f64 = -1.984_126_982_985_794_931_34e-04;
    const S4: f64 = 2.755_731_370_707_006_767_89e-06;
    const S5: f64 = -2.505_076_025_340_686_341_95e-08;
    const S6: f64 = 1.589_690_995_211_550_102_21e-10;
    const C1: f64 = 4.166_666_666_666_660_190_37e-02;
    const C2: f64 = -1.388_888_888_887_410_957_49e-03;
    const C3: f64 = 2.480_158_728_947_672_941_78e-05;
    const C4: f64 = -2.755_731_435_139_066_330_35e-07;
    const C5: f64 = 2.087_572_321_298_174_827_90e-09;
    const C6: f64 = -1.135_964_755_778_819_482_65e-11;
    let v = z * r;
    let sp = S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)));
    let s = r + v * (S1 + z * sp);
    let cr = z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6)))));
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    let c = w + (((1.0 - w) - hz) + z * cr);
    match (n as i64).rem_euclid(4) {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

/// `y.atan2(x)`: the angle of the point `(x, y)` in `(−π, π]`, to within about one ulp (see the
/// module docs).
///
/// Without branches on the data, which a pass over a log's random-looking headings would
/// mispredict: with `a ≤ b` the smaller and larger of `|x|`, `|y|`, the angle `atan(a / b)` in
/// `[0, π/4]` is `atan(t)` for `a ≤ b tan(π/8)` and `π/4 + atan(t)` with `t = (a − b) / (a + b)`
/// above, so `|t| ≤ tan(π/8)` in one division, inside the range (`|t| < 7/16`) of fdlibm's
/// polynomial. The octant then follows from the order of `|x|`, `|y|` and the signs.
#[inline]
pub fn atan2(y: f64, x: f64) -> f64 {
    let (ax, ay) = (x.abs(), y.abs());
    // Zeros (signed), infinities and NaN keep the standard library's exact conventions.
    if !(ax > 0.0 && ay > 0.0 && ax < f64::INFINITY && ay < f64::INFINITY) {
        return y.atan2(x);
    }
    const TAN_PI_8: f64 = 0.414_213_562_373_095_03;
    // fdlibm's high parts of π/4 and π/2 are the nearest doubles, the standard constants.
    const PIO4_HI: f64 = std::f64::consts::FRAC_PI_4;
    const PIO4_LO: f64 = 3.061_616_997_868_383_017_93e-17;
    const PIO2_HI: f64 = std::f64::consts::FRAC_PI_2;
    const PIO2_LO: f64 = 6.123_233_995_736_766_035_87e-17;
    const PI_HI: f64 = std::f64::consts::PI;
    const PI_LO: f64 = 1.224_646_799_147_353_177_2e-16;
    let swap = ay > ax;
    let (a, b) = (select(swap, ax, ay), select(swap, ay, ax));
    let mid = a > TAN_PI_8 * b;
    let t = select(mid, a - b, a) / select(mid, a + b, b);
    // hi + lo + atan(t), with atan(t) = t − t (s1 + s2) as s_atan.c forms it.
    let r = select(mid, PIO4_HI, 0.0) - ((t * atan_tail(t) - select(mid, PIO4_LO, 0.0)) - t);
    let r = select(swap, (PIO2_HI - r) + PIO2_LO, r);
    let r = select(x < 0.0, (PI_HI - r) + PI_LO, r);
    // The sign of y, as a sign bit.
    f64::from_bits(r.to_bits() | (y.to_bits() & (1 << 63)))
}

/// `if c { a } else { b }` as bit masks, so that the compiler does not branch on the data.
#[inline(always)]
fn select(c: bool, a: f64, b: f64) -> f64 {
    let m = 0u64.wrapping_sub(u64::from(c));
    f64::from_bits((a.to_bits() & m) | (b.to_bits() & !m))
}

/// `(t − atan t) / t` for `|t| < 7/16`: fdlibm's odd polynomial of `atan` (`s_atan.c`), its
/// terms after the first, in two halves that evaluate in parallel.
#[inline]
fn atan_tail(t: f64) -> f64 {
    const AT: [f64; 11] = [
        3.333_333_333_333_293_180_27e-01,
        -1.999_999_999_987_648_324_76e-01,
        1.428_571_427_250_346_637_11e-01,
        -1.111_111_040_546_235_578_80e-01,
        9.090_887_133_436_506_561_96e-02,
        -7.691_876_205_044_829_994_95e-02,
        6.661_073_137_387_531_206_69e-02,
        -5.833_570_133_790_573_486_45e-02,
        4.976_877_994_615_932_360_17e-02,
        -3.653_157_274_421_691_552_70e-02,
        1.628_582_011_536_578_236_23e-02,
    ];
    let z = t * t;
    let w = z * z;
    let s1 = z * (AT[0] + w * (AT[2] + w * (AT[4] + w * (AT[6] + w * (AT[8] + w * AT[10])))));
    let s2 = w * (AT[1] + w * (AT[3] + w * (AT[5] + w * (AT[7] + w * AT[9]))));
    s1 + s2
}

/// `s.atan2(c)`, with a series for the small angles that compensated data mostly have: for
/// `|s| ≤ c / 64` the odd series of `atan(s / c)` to the `t¹¹` term is exact to rounding
/// (the first term left out is below `t¹³ / 13 < 2.4e-25`); other angles use
/// [`atan2`]. Both are several times cheaper than the C library's `atan2`, which
/// dominated the scoring passes.
#[inline]
pub fn angle_of(s: f64, c: f64) -> f64 {
    if c > 0.0 && s.abs() * 64.0 <= c {
        let t = s / c;
        let t2 = t * t;
        t * (1.0
            - t2 * (1.0 / 3.0 - t2 * (1.0 / 5.0 - t2 * (1.0 / 7.0 - t2 * (1.0 / 9.0 - t2 / 11.0)))))
    } else {
        atan2(s, c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_small_angle_series_is_atan2_to_rounding() {
        let mut worst = 0.0f64;
        for i in 0..=20_000 {
            let t = (i as f64 / 20_000.0 - 0.5) * 2.0 / 64.0;
            for c in [1e-3, 1.0, 4.8e4] {
                let (a, b) = (angle_of(t * c, c), (t * c).atan2(c));
                worst = worst.max((a - b).abs() / b.abs().max(f64::MIN_POSITIVE));
            }
        }
        // A few units in the last place: the series and atan2 round differently.
        assert!(worst < 1e-15, "relative difference {worst:e}");
        assert_eq!(angle_of(1.0, 0.0), 1f64.atan2(0.0));
        assert_eq!(angle_of(-1.0, -1.0), atan2(-1.0, -1.0));
        assert!(angle_of(f64::NAN, 1.0).is_nan());
    }

    /// The distance of `a` from `b` in units in the last place of `b`.
    fn ulps(a: f64, b: f64) -> f64 {
        if a == b {
            return 0.0;
        }
        let ulp = f64::from_bits(b.abs().to_bits() + 1) - b.abs();
        (a - b).abs() / ulp
    }

    #[test]
    fn sin_cos_agrees_with_the_standard_library() {
        let mut x = -1000.0f64;
        while x < 1000.0 {
            let (s, c) = sin_cos(x);
            assert!(
                (s - x.sin()).abs() < 4e-16 && (c - x.cos()).abs() < 4e-16,
                "{x}"
            );
            x += 0.0137;
        }
        assert!(sin_cos(f64::NAN).0.is_nan());
        assert_eq!(sin_cos(1e7), 1e7f64.sin_cos());
    }

    #[test]
    fn atan2_is_within_two_ulps_of_the_standard_library() {
        let mut rng = crate::rng::Rng::new(11);
        let mut worst = 0.0f64;
        for _ in 0..400_000 {
            // Magnitudes over many decades, every quadrant, and ratios near each boundary of the
            // reduction (tan(π/8), 1, tan(3π/8)).
            let x = (rng.uniform() - 0.5) * 10f64.powf(rng.uniform() * 12.0 - 6.0);
            let y = (rng.uniform() - 0.5) * 10f64.powf(rng.uniform() * 12.0 - 6.0);
            worst = worst.max(ulps(atan2(y, x), y.atan2(x)));
            for edge in [0.414_213_562_373_095, 1.0, 2.414_213_562_373_095] {
                let t = edge * (1.0 + (rng.uniform() - 0.5) * 1e-12);
                worst = worst.max(ulps(atan2(t, 1.0), t.atan2(1.0)));
                worst = worst.max(ulps(atan2(-t, -1.0), (-t).atan2(-1.0)));
            }
        }
        // fdlibm's polynomial is within one ulp; the reduction's quotient adds half an ulp to
        // its argument.
        assert!(worst <= 2.0, "worst {worst} ulps");
    }

    #[test]
    fn atan2_special_values_are_the_standard_librarys() {
        let values = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            1e-300,
            -1e300,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            f64::MIN_POSITIVE / 4.0,
        ];
        for &y in &values {
            for &x in &values {
                let (a, b) = (atan2(y, x), y.atan2(x));
                assert!(
                    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()) || ulps(a, b) <= 2.0,
                    "atan2({y}, {x}) = {a}, std {b}"
                );
            }
        }
    }
}

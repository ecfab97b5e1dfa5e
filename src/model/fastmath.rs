//! The two transcendental kernels of the right-hand side that libm makes general and slow: the
//! attack angle (an atan2 restricted to the upper half-plane) and powers of positive numbers.
//!
//! glibc's `atan2` and `pow` are correctly rounded in almost every case at the price of
//! multi-precision fallbacks; here they cost ~45% of the right-hand side (`perf`, README). These
//! versions stay within a few ulp (the tests below bound them against std), are branch-light,
//! and give the same bits on every platform.

// fdlibm's constants are kept digit for digit as published, with their excess precision.
#![allow(clippy::excessive_precision)]

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

// fdlibm's atan (FreeBSD msun s_atan.c, Sun Microsystems 1993, freely redistributable): atan(c)
// split into a high and a low part at the reduction points 1/2 and 1, and the odd minimax
// polynomial on |t| ≤ 7/16.
const ATAN_HALF_HI: f64 = 4.636_476_090_008_060_935_15e-1;
const ATAN_HALF_LO: f64 = 2.269_877_745_296_168_709_24e-17;
/// atan 1 = π/4 (fdlibm's 7.85398163397448278999e-01 is exactly this double).
const ATAN_ONE_HI: f64 = FRAC_PI_4;
const ATAN_ONE_LO: f64 = 3.061_616_997_868_383_017_93e-17;
const AT: [f64; 11] = [
    3.333_333_333_333_293_180_27e-1,
    -1.999_999_999_987_648_324_76e-1,
    1.428_571_427_250_346_637_11e-1,
    -1.111_111_040_546_235_578_80e-1,
    9.090_887_133_436_506_561_96e-2,
    -7.691_876_205_044_829_994_95e-2,
    6.661_073_137_387_531_206_69e-2,
    -5.833_570_133_790_573_486_45e-2,
    4.976_877_994_615_932_360_17e-2,
    -3.653_157_274_421_691_552_70e-2,
    1.628_582_011_536_578_236_23e-2,
];
/// Reduction thresholds of fdlibm's atan: 7/16 and 11/16.
const ATAN_DIRECT_MAX: f64 = 7.0 / 16.0;
const ATAN_HALF_MAX: f64 = 11.0 / 16.0;

/// atan(t) for t ∈ [0, 1] (fdlibm's reduction to |t'| ≤ 7/16 about 0, 1/2 or 1).
#[inline(always)]
fn atan_unit(t: f64) -> f64 {
    let (x, hi, lo) = if t < ATAN_DIRECT_MAX {
        (t, 0.0, 0.0)
    } else if t < ATAN_HALF_MAX {
        ((2.0 * t - 1.0) / (2.0 + t), ATAN_HALF_HI, ATAN_HALF_LO)
    } else {
        ((t - 1.0) / (t + 1.0), ATAN_ONE_HI, ATAN_ONE_LO)
    };
    let z = x * x;
    let w = z * z;
    let s1 = z * (AT[0] + w * (AT[2] + w * (AT[4] + w * (AT[6] + w * (AT[8] + w * AT[10])))));
    let s2 = w * (AT[1] + w * (AT[3] + w * (AT[5] + w * (AT[7] + w * AT[9]))));
    hi - ((x * (s1 + s2) - lo) - x)
}

/// atan2(s, c) for s ≥ 0: the angle in [0, π] between a unit axis and a direction whose cosine
/// and sine with it are `c` and `s` (the attack angle). NaN in, NaN out; (0, 0) gives 0.
#[inline]
pub fn angle_from_sin_cos(s: f64, c: f64) -> f64 {
    let ac = c.abs();
    let angle_to_axis = if s <= ac {
        if ac == 0.0 {
            return 0.0;
        }
        atan_unit(s / ac)
    } else {
        FRAC_PI_2 - atan_unit(ac / s)
    };
    if c < 0.0 {
        PI - angle_to_axis
    } else {
        angle_to_axis
    }
}

/// π split into the double nearest to it and the rest, for exact reflections π − x near π.
const PI_HI: f64 = PI;
const PI_LO: f64 = 1.224_646_799_147_353_207_2e-16;
/// Taylor coefficients (−1)^k/(2k+1)! of sin x / x for k = 1..=11: on |x| ≤ π/2 the first
/// omitted term, (π/2)^24/25!, is below 10⁻²⁰, so the truncation is far below one ulp.
const SIN_TAYLOR: [f64; 11] = [
    -1.0 / 6.0,
    1.0 / 120.0,
    -1.0 / 5_040.0,
    1.0 / 362_880.0,
    -1.0 / 39_916_800.0,
    1.0 / 6_227_020_800.0,
    -1.0 / 1_307_674_368_000.0,
    1.0 / 355_687_428_096_000.0,
    -1.0 / 121_645_100_408_832_000.0,
    1.0 / 51_090_942_171_709_440_000.0,
    -1.0 / 25_852_016_738_884_976_640_000.0,
];

/// sin x for x ∈ [0, 2π] (the ranges of θ1 and θ2 in eq 12), by reflection onto [0, π/2] and the
/// Taylor series there: a few ulp, no general range reduction.
#[inline]
pub fn sin_0_2pi(x: f64) -> f64 {
    // Each reflection is one exact subtraction (Sterbenz) plus the low part of π or 2π.
    let (x, sign) = if x <= FRAC_PI_2 {
        (x, 1.0)
    } else if x <= PI_HI {
        ((PI_HI - x) + PI_LO, 1.0)
    } else if x <= 1.5 * PI_HI {
        ((x - PI_HI) - PI_LO, -1.0)
    } else {
        ((2.0 * PI_HI - x) + 2.0 * PI_LO, -1.0)
    };
    let z = x * x;
    let mut p = SIN_TAYLOR[10];
    for c in SIN_TAYLOR[..10].iter().rev() {
        p = c + z * p;
    }
    sign * (x + x * (z * p))
}

/// x^y for x ≥ 0 and y > 0 as exp(y ln x), cheaper than `powf`: relative error within
/// (4 + |y ln x|) ε (the rounding of y ln x adds |y ln x| ε to the two calls' own); 0^y = 0.
#[inline(always)]
pub fn pow_positive(x: f64, y: f64) -> f64 {
    (y * x.ln()).exp()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic sweep of angles with dense sampling near 0, π/2 and π.
    fn angles() -> impl Iterator<Item = f64> {
        let uniform = (0..=200_000).map(|k| PI * k as f64 / 200_000.0);
        let near = [0.0, FRAC_PI_2, PI].into_iter().flat_map(|a0| {
            (1..=300).flat_map(move |k| {
                let d = 10f64.powf(-(k as f64) / 20.0);
                [a0 - d, a0 + d]
            })
        });
        uniform.chain(near).filter(|a| (0.0..=PI).contains(a))
    }

    #[test]
    fn angle_matches_std_atan2_within_two_ulp_of_pi() {
        let mut worst = 0.0f64;
        for a in angles() {
            let (s, c) = (a.sin(), a.cos());
            let got = angle_from_sin_cos(s, c);
            let want = s.atan2(c);
            worst = worst.max((got - want).abs());
        }
        // One ulp at π is 4.4e-16.
        assert!(worst <= 2.0 * 4.5e-16, "worst |Δ| = {worst:e}");
    }

    #[test]
    fn angle_is_exact_at_the_reduction_points_and_handles_the_corners() {
        assert_eq!(angle_from_sin_cos(0.0, 1.0), 0.0);
        assert_eq!(angle_from_sin_cos(0.0, -1.0), PI);
        assert_eq!(angle_from_sin_cos(1.0, 0.0), FRAC_PI_2);
        assert_eq!(angle_from_sin_cos(0.0, 0.0), 0.0);
        assert!((angle_from_sin_cos(1.0, 1.0) - PI / 4.0).abs() <= 1.2e-16);
        assert!((angle_from_sin_cos(1.0, -1.0) - 3.0 * PI / 4.0).abs() <= 4.5e-16);
        assert!(angle_from_sin_cos(f64::NAN, 1.0).is_nan());
        assert!(angle_from_sin_cos(1.0, f64::NAN).is_nan());
        // Unnormalised arguments: only the ratio matters.
        let a = 0.3f64;
        assert!((angle_from_sin_cos(7.0 * a.sin(), 7.0 * a.cos()) - a).abs() < 1e-16);
    }

    #[test]
    fn sine_matches_std_within_a_few_ulp_on_zero_to_two_pi() {
        let mut worst_abs = 0.0f64;
        for k in 0..=400_000 {
            let x = 2.0 * PI * k as f64 / 400_000.0;
            let (got, want) = (sin_0_2pi(x), x.sin());
            worst_abs = worst_abs.max((got - want).abs());
            // Relative accuracy where sin is small: near 0, π and 2π.
            if want.abs() < 1e-3 && want != 0.0 {
                assert!(
                    ((got - want) / want).abs() < 1e-12,
                    "sin({x}) = {got} vs {want}"
                );
            }
        }
        assert!(worst_abs <= 4.0 * f64::EPSILON, "worst |Δ| = {worst_abs:e}");
        for &d in &[1e-300, 1e-12, 1e-6] {
            assert!((sin_0_2pi(d) - d.sin()).abs() <= d * f64::EPSILON);
            assert!(((sin_0_2pi(PI - d) - (PI - d).sin()) / d).abs() < 1e-9);
        }
        assert_eq!(sin_0_2pi(0.0), 0.0);
    }

    #[test]
    fn power_matches_powf_to_a_few_ulp() {
        for &y in &[0.2, 0.5, 0.7, 0.85, 1.8, 2.0] {
            for k in 0..=20_000 {
                let x = 1e-6 * 10f64.powf(k as f64 * 9.0 / 20_000.0);
                let (got, want) = (pow_positive(x, y), x.powf(y));
                // exp(y ln x) adds the rounding of y ln x, relative |y ln x| ε, to the calls' own.
                let bound = (4.0 + (y * x.ln()).abs()) * f64::EPSILON;
                assert!(
                    ((got - want) / want).abs() < bound,
                    "{x}^{y}: {got} vs {want}"
                );
            }
        }
        assert_eq!(pow_positive(0.0, 1.8), 0.0);
        assert_eq!(pow_positive(1.0, 0.2), 1.0);
    }
}

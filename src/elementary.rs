//! Elementary functions written once over the lane type ([`crate::lanes::Lanes`]): e^x, ln x and
//! Estrin's polynomial scheme, exact IEEE operations in a fixed order (no FMA), so one member and
//! four members at once get the same bits. The model's kernels (`model::kernels`) build on them,
//! and the step-size controller (`integrate::dopri5`) takes its `ln` and `exp` from here rather
//! than from libm, whose bits the lane stepper could not reproduce on four lanes at once.

use crate::lanes::{lane_constants, LaneMask, Lanes};

pub(crate) const EXPONENT_BIAS: i64 = 1023;
pub(crate) const MANTISSA_BITS: u32 = 52;
pub(crate) const MANTISSA_MASK: u64 = (1 << MANTISSA_BITS) - 1;
/// Bits of 1.0: a mantissa with this exponent lies in [1, 2).
pub(crate) const ONE_BITS: u64 = (EXPONENT_BIAS as u64) << MANTISSA_BITS;

/// 1/i! for i = 0..=13: e^r = Σ r^i/i! on |r| ≤ ln 2 / 2, where the first term left out,
/// r^14/14!, is below 5 × 10⁻¹⁸ (a fortieth of 2⁻⁵²).
const EXP_TAYLOR: [f64; 14] = [
    1.0,
    1.0,
    1.0 / 2.0,
    1.0 / 6.0,
    1.0 / 24.0,
    1.0 / 120.0,
    1.0 / 720.0,
    1.0 / 5040.0,
    1.0 / 40320.0,
    1.0 / 362880.0,
    1.0 / 3628800.0,
    1.0 / 39916800.0,
    1.0 / 479001600.0,
    1.0 / 6227020800.0,
];
/// ln 2 in two parts (Cody & Waite): the high part has 32 significant bits, so k · it is exact
/// for every |k| < 2^20, and r = x − k ln 2 loses nothing to cancellation.
const LN_2_HI: f64 = 0.693_147_180_369_123_8;
const LN_2_LO: f64 = 1.908_214_929_270_587_7e-10;
/// 1.5 · 2^52: adding it rounds a double of magnitude < 2^51 to an integer (to nearest, ties to
/// even) held in the sum's low mantissa bits.
const ROUND_TO_INTEGER: f64 = 6_755_399_441_055_744.0;
/// |x| up to which e^x is normal and finite with room for k's rounding; beyond, NaN and ±∞ go to
/// libm's `exp`.
const EXP_FAST_LIMIT: f64 = 700.0;

/// e^x: x = k ln 2 + r with |r| ≤ ln 2 / 2, e^r by its Taylor polynomial in Estrin's scheme,
/// and 2^k from the bits. No table: every lane does the same arithmetic, nothing is gathered.
/// Within 3 × 2⁻⁵² of libm's `exp` on |x| ≤ 700 (the unit tests hold it there);
/// |x| > 700, ∞ and NaN go to `exp`.
#[inline(always)]
pub fn exp(x: f64) -> f64 {
    exp_lanes(x)
}

/// [`exp`] lane by lane.
#[inline(always)]
pub fn exp_lanes<L: Lanes>(x: L) -> L {
    let in_range = x.abs().le(L::splat(EXP_FAST_LIMIT));
    L::patch(
        in_range,
        #[inline(always)]
        || {
            let shifted = x * L::splat(std::f64::consts::LOG2_E) + L::splat(ROUND_TO_INTEGER);
            let k = shifted - L::splat(ROUND_TO_INTEGER);
            let r = (x - k * L::splat(LN_2_HI)) - k * L::splat(LN_2_LO);
            // k sits in the low bits of `shifted` (two's complement): 2^k = (k + bias) << 52.
            let scale = L::from_fn(
                #[inline(always)]
                |i| {
                    f64::from_bits(
                        (shifted.lane(i).to_bits().wrapping_add(EXPONENT_BIAS as u64))
                            << MANTISSA_BITS,
                    )
                },
            );
            estrin(lane_constants!(L, EXP_TAYLOR), r) * scale
        },
        |i| x.lane(i).exp(),
    )
}

/// 2 atanh(s)/s = Σ 2 s^(2i)/(2i + 1), i = 0..10, in s²: with |s| ≤ (√2 − 1)/(√2 + 1) the first
/// term left out is below 2⁻⁶⁰ of the sum.
const LN_ATANH_OVER_S: [f64; 11] = [
    2.0,
    2.0 / 3.0,
    2.0 / 5.0,
    2.0 / 7.0,
    2.0 / 9.0,
    2.0 / 11.0,
    2.0 / 13.0,
    2.0 / 15.0,
    2.0 / 17.0,
    2.0 / 19.0,
    2.0 / 21.0,
];

/// ln x: x = m · 2^e with m ∈ [√2/2, √2), ln m = 2 atanh(s) with s = (m − 1)/(m + 1) by its odd
/// series in Estrin's scheme, and ln x = e ln 2 (in two parts, as [`exp`]'s) + ln m. No table.
/// Within 3 × 2⁻⁵² of libm's `ln` on normal x (the unit tests hold it there); zero,
/// subnormals, negative x, ∞ and NaN go to `ln`. For the step-size controller, whose bits the
/// scalar and the lane stepper must share.
#[inline(always)]
pub fn ln(x: f64) -> f64 {
    ln_lanes(x)
}

/// [`ln`] lane by lane.
#[inline(always)]
pub fn ln_lanes<L: Lanes>(x: L) -> L {
    let normal = x
        .ge(L::splat(f64::MIN_POSITIVE))
        .and(x.le(L::splat(f64::MAX)));
    L::patch(
        normal,
        #[inline(always)]
        || {
            // m ∈ [1, 2) and e from the bits, then m > √2 folded to m/2 (exact) with e + 1.
            let m = L::from_fn(
                #[inline(always)]
                |i| f64::from_bits((x.lane(i).to_bits() & MANTISSA_MASK) | ONE_BITS),
            );
            let e = L::from_fn(
                #[inline(always)]
                |i| ((x.lane(i).to_bits() >> MANTISSA_BITS) as i64 - EXPONENT_BIAS) as f64,
            );
            let above = m.gt(L::splat(std::f64::consts::SQRT_2));
            let m = L::select(above, m * L::splat(0.5), m);
            let e = L::select(above, e + L::splat(1.0), e);
            let s = (m - L::splat(1.0)) / (m + L::splat(1.0));
            let ln_m = s * estrin(lane_constants!(L, LN_ATANH_OVER_S), s * s);
            e * L::splat(LN_2_HI) + (e * L::splat(LN_2_LO) + ln_m)
        },
        |i| x.lane(i).ln(),
    )
}

/// Most coefficients [`estrin`] takes: 2^ESTRIN_LEVELS.
const ESTRIN_LEVELS: u32 = 5;

/// Σ c_i t^i by Estrin's scheme: pairs c_2i + c_2i+1 t, then pairs of those in t², and so on.
/// The levels are written out rather than looped over: with `N` a constant each level's loop has
/// a constant trip count and unrolls into the tree of depth ⌈log₂ N⌉. (As a nested loop the
/// four-lane form, four times larger before vectorization, stayed a loop in the right-hand side:
/// the atan2 kernel's 20 coefficients cost 130 instructions of loop control and stack traffic.)
#[inline(always)]
#[allow(unused_assignments)] // the last level's square of t is never read
pub(crate) fn estrin<L: Lanes, const N: usize>(c: &[L; N], t: L) -> L {
    const {
        assert!(
            N >= 1 && N <= 1 << ESTRIN_LEVELS,
            "estrin takes 1 to 32 coefficients"
        )
    };
    // The first level reads the coefficients where they are (a table in memory, for four lanes:
    // `Lanes::constants`); the rest work on its results.
    let mut a = [L::splat(0.0); N];
    for i in 0..N / 2 {
        a[i] = c[2 * i] + t * c[2 * i + 1];
    }
    if N % 2 == 1 {
        a[N / 2] = c[N - 1];
    }
    let mut len = N / 2 + N % 2;
    let mut power = t * t;
    macro_rules! level {
        () => {
            if len > 1 {
                let half = len / 2;
                for i in 0..half {
                    a[i] = a[2 * i] + power * a[2 * i + 1];
                }
                if len % 2 == 1 {
                    a[half] = a[len - 1];
                }
                len = half + len % 2;
                power = power * power;
            }
        };
    }
    // ESTRIN_LEVELS of them, the first above.
    level!();
    level!();
    level!();
    level!();
    debug_assert_eq!(len, 1);
    a[0]
}

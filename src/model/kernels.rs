//! Low-latency kernels for the coefficient law's attack angle, powers and sines.
//!
//! In an integration every right-hand side waits for the previous one, and the longest chain
//! inside it runs α → θ1 = π (2α/π)^1.8 → sin θ1 (eq 12, and θ2 = 2π (2α/π − 1)^0.7 past
//! broadside): libm's general `pow` and `sin` take about 38 and 29 ns of latency each here.
//! Every exponent the law evaluates on each call is a fraction with a small denominator
//! (1.8 = 9/5, 0.7 = 7/10 and the Reynolds factor's 0.2 = 1/5), so x^(a/b) splits exactly into
//! the binary exponent part 2^k · 2^(j/b) (a table of b values) and a polynomial in the mantissa,
//! evaluated in Estrin's scheme (a tree of depth log₂ of its length, not a chain of one
//! multiply-add per term). The sines' arguments are π times [0, 2], folded exactly onto
//! [0, π/2] and evaluated the same way, and α itself comes from an atan2 of the same kind (α is
//! where the chain starts). The sine of a power, sin θ1 and sin θ2 as functions of 2α/π and
//! 2α/π − 1, is one kernel ([`PiecewiseSine`]) wherever that argument lies in [2⁻¹⁰, 1): a
//! polynomial per eighth of a binade, picked and centred by the argument's bits, so the chain
//! waits for one table lookup and one polynomial instead of a power and then a sine (the power
//! and sine kernels serve the rest of the range). No FMA (outputs must not depend on the CPU).
//!
//! The tables are Chebyshev interpolants computed in 50-digit arithmetic
//! (`docs/kernels/fit_coefficients.py` regenerates `kernel_tables.rs`; `tests/kernel_tables.rs`
//! checks that it does). Accuracy against 40-digit arithmetic at 20,000 random points each:
//! relative error at most 3.7, 4.3 and 3.0 × 2⁻⁵² for x^0.2 (x ∈ e^±14), x^1.8 and x^0.7
//! (x ∈ [e^−40, 1]), 2.7 × 2⁻⁵² for sin πy (y ∈ [0, 2]) and 1.7 × 2⁻⁵² for atan2 (the upper
//! half-plane), against libm's < 1: ten orders of magnitude below anything the integration
//! resolves. The piecewise sines' polynomials, evaluated exactly, are within 5.7 × 10⁻¹⁷
//! absolutely (the rounding of their constant terms) and 1.0 × 10⁻¹⁶ relatively where
//! |sin| ≥ 0.1; in doubles they agree with the power-then-sine path to within 3 × 2⁻⁵² of
//! |sin| plus the part of the power's rounding the sine passes on. (`powf(x, 1.8)` raises to
//! the double nearest 1.8, which is not 9/5; the kernels follow the paper's exponents.) The
//! unit tests hold them to `powf`, `sin` and `atan2`.

use crate::lanes::{splat_array, LaneMask, Lanes};

include!("kernel_tables.rs");

const EXPONENT_BIAS: i64 = 1023;
const MANTISSA_BITS: u32 = 52;
const MANTISSA_MASK: u64 = (1 << MANTISSA_BITS) - 1;
/// Bits of 1.0: a mantissa with this exponent lies in [1, 2).
const ONE_BITS: u64 = (EXPONENT_BIAS as u64) << MANTISSA_BITS;
/// Binary exponents k for which 2^k · [1, 4) stays normal and finite.
const SCALE_EXPONENTS: std::ops::RangeInclusive<i64> = -1020..=1020;

/// x^(numerator/DEN) for x > 0: `N` polynomial coefficients of m^(numerator/DEN) on m ∈ [1, 2]
/// in t = m − 1.5, and 2^(j/DEN) for j = 0..DEN.
#[derive(Debug)]
pub struct RationalPower<const N: usize, const DEN: usize> {
    pub numerator: i64,
    pub mantissa_poly: [f64; N],
    pub two_to_fraction: [f64; DEN],
}

impl<const N: usize, const DEN: usize> RationalPower<N, DEN> {
    /// x^(numerator/DEN). Zero, subnormals, results outside the normal range, ∞ and NaN go to
    /// `powf` (in the law: only x = 0, nose-first or exactly broadside).
    #[inline(always)]
    pub fn pow(&self, x: f64) -> f64 {
        self.pow_lanes(x)
    }

    /// x's bits, k, j and whether the fast path applies (a function, not a closure, so that it is
    /// inlined into the AVX2 code and its four uses per lane fold into one).
    #[inline(always)]
    fn split(&self, x: f64) -> (u64, i64, usize, bool) {
        let bits = x.to_bits();
        let e = (bits >> MANTISSA_BITS) as i64 - EXPONENT_BIAS;
        let n = self.numerator * e;
        let (k, j) = (n.div_euclid(DEN as i64), n.rem_euclid(DEN as i64) as usize);
        let fast = (f64::MIN_POSITIVE..=f64::MAX).contains(&x) && SCALE_EXPONENTS.contains(&k);
        (bits, k, j, fast)
    }

    /// [`Self::pow`] lane by lane: the exponent split and the table lookups per lane (exact
    /// integer work), the polynomial on all lanes at once, `powf` for the lanes it is for.
    #[inline(always)]
    pub fn pow_lanes<L: Lanes>(&self, x: L) -> L {
        // x = m · 2^e with m ∈ [1, 2); numerator · e = DEN · k + j, so
        // x^(numerator/DEN) = m^(numerator/DEN) · 2^(j/DEN) · 2^k.
        let fast = L::Mask::from_fn(
            #[inline(always)]
            |i| self.split(x.lane(i)).3,
        );
        let m = L::from_fn(
            #[inline(always)]
            |i| f64::from_bits((self.split(x.lane(i)).0 & MANTISSA_MASK) | ONE_BITS),
        );
        let fraction = L::from_fn(
            #[inline(always)]
            |i| self.two_to_fraction[self.split(x.lane(i)).2],
        );
        let scale = L::from_fn(
            #[inline(always)]
            |i| two_to(self.split(x.lane(i)).1),
        );
        let exponent = self.numerator as f64 / DEN as f64;
        L::patch(
            fast,
            #[inline(always)]
            || estrin(&splat_array(&self.mantissa_poly), m - L::splat(1.5)) * fraction * scale,
            |i| x.lane(i).powf(exponent),
        )
    }
}

/// sin(πy) for y ∈ [0, 2] (other y go to `sin`): sin(πy) = −sin(π(y − 1)) and
/// sin(πv) = sin(π(1 − v)) fold y onto v ∈ [0, 1/2] without rounding (both differences are exact).
#[inline(always)]
pub fn sin_pi(y: f64) -> f64 {
    sin_pi_lanes(y)
}

/// [`sin_pi`] lane by lane.
#[inline(always)]
pub fn sin_pi_lanes<L: Lanes>(y: L) -> L {
    let in_range = y.ge(L::splat(0.0)).and(y.le(L::splat(2.0)));
    L::patch(
        in_range,
        #[inline(always)]
        || {
            let past_one = y.gt(L::splat(1.0));
            let y1 = L::select(past_one, y - L::splat(1.0), y);
            let sign = L::select(past_one, L::splat(-1.0), L::splat(1.0));
            let v = L::select(y1.gt(L::splat(0.5)), L::splat(1.0) - y1, y1);
            sign * v * estrin(&splat_array(&SIN_PI_OVER_V), v * v)
        },
        |i| (std::f64::consts::PI * y.lane(i)).sin(),
    )
}

/// atan2(y, x) ∈ [0, π] for y ≥ 0, given y² as well (the caller has it: y is a norm).
/// With z = min(y, |x|)/max(y, |x|), atan z = z · P(z²), and z² = min(y², x²)/max(y², x²) needs
/// no square root, so the polynomial need not wait for y's `sqrt` (only the final product does).
/// Both zero, subnormal or non-finite squares go to `atan2`.
#[inline(always)]
pub fn atan2_upper(y: f64, y_sq: f64, x: f64) -> f64 {
    atan2_upper_lanes(y, y_sq, x)
}

/// [`atan2_upper`] lane by lane.
#[inline(always)]
pub fn atan2_upper_lanes<L: Lanes>(y: L, y_sq: L, x: L) -> L {
    let ax = x.abs();
    let x_sq = x * x;
    let steep = y.gt(ax);
    let (num, den) = (L::select(steep, x_sq, y_sq), L::select(steep, y_sq, x_sq));
    let den_normal = den
        .ge(L::splat(f64::MIN_POSITIVE))
        .and(den.le(L::splat(f64::MAX)));
    L::patch(
        den_normal,
        #[inline(always)]
        || {
            let w = num / den;
            let z = L::select(steep, ax / y, y / ax);
            let base = z * estrin(&splat_array(&ATAN_OVER_Z), w - L::splat(0.5));
            let forward = x.ge(L::splat(0.0));
            let shallow = L::select(forward, base, L::splat(std::f64::consts::PI) - base);
            let half_pi = L::splat(std::f64::consts::FRAC_PI_2);
            let steep_angle = L::select(forward, half_pi - base, half_pi + base);
            L::select(steep, steep_angle, shallow)
        },
        |i| y.lane(i).atan2(x.lane(i)),
    )
}

/// Bits of the mantissa that pick a piece of a [`PiecewiseSine`] within its binade (8 pieces).
const PIECE_BITS: u32 = 3;
/// Shift from a double's bits to its piece within the binade (exponent and top mantissa bits).
const PIECE_SHIFT: u32 = MANTISSA_BITS - PIECE_BITS;

/// sin(c π x^p) for x ∈ [2^`low_binade`, 1), the law's sine of a power fused into one kernel:
/// each binade is cut into 2^PIECE_BITS equal pieces, each with a polynomial in d = x − (its
/// centre). The piece and its centre come from x's bits, so the whole kernel is one table
/// lookup and one Estrin polynomial instead of a power followed by a sine (this is the longest
/// chain of the right-hand side). Outside its range it returns `None`, for the caller's
/// power-then-sine path.
#[derive(Debug)]
pub struct PiecewiseSine<const N: usize, const PIECES: usize> {
    pub low_binade: i64,
    pub pieces: [[f64; N]; PIECES],
}

impl<const N: usize, const PIECES: usize> PiecewiseSine<N, PIECES> {
    #[inline(always)]
    pub fn eval(&self, x: f64) -> Option<f64> {
        let (value, covered) = self.eval_lanes(x);
        covered.then_some(value)
    }

    /// [`Self::eval`] lane by lane: the value, and the mask of lanes the pieces cover (the
    /// others' values are meaningless). Each lane gathers its own piece's coefficients.
    #[inline(always)]
    pub fn eval_lanes<L: Lanes>(&self, x: L) -> (L, L::Mask) {
        Self::eval_lanes_from(
            #[inline(always)]
            |_| self,
            x,
        )
    }

    /// [`Self::eval_lanes`] with each lane i evaluating the kernel `table(i)`: lanes that need
    /// different sines of a power (the law's θ1 and θ2 sides) share one gather and one
    /// polynomial, and each gets the bits its own kernel gives it alone.
    #[inline(always)]
    pub fn eval_lanes_from<'t, L: Lanes>(table: impl Fn(usize) -> &'t Self, x: L) -> (L, L::Mask)
    where
        Self: 't,
    {
        // The table has a piece for every 2^PIECE_BITS-th of each binade from 2^low to 1, so one
        // unsigned comparison rejects x < 2^low, x ≥ 1, negatives and NaN.
        let piece = |i: usize| {
            let low_bits = ((table(i).low_binade + EXPONENT_BIAS) as u64) << MANTISSA_BITS;
            (x.lane(i).to_bits().wrapping_sub(low_bits) >> PIECE_SHIFT) as usize
        };
        let covered = L::Mask::from_fn(
            #[inline(always)]
            |i| piece(i) < PIECES,
        );
        // An uncovered lane reads piece 0 (its value is discarded).
        let piece_of = |i: usize| {
            let p = piece(i);
            if p < PIECES {
                p
            } else {
                0
            }
        };
        let mut coefficients = [L::splat(0.0); N];
        for (c, coefficient) in coefficients.iter_mut().enumerate() {
            *coefficient = L::from_fn(
                #[inline(always)]
                |i| table(i).pieces[piece_of(i)][c],
            );
        }
        // The centre keeps x's sign, exponent and top PIECE_BITS mantissa bits and sets the next
        // one; x − centre is exact (both lie in one binade).
        let keep = !((1u64 << PIECE_SHIFT) - 1);
        let centre = L::from_fn(
            #[inline(always)]
            |i| f64::from_bits((x.lane(i).to_bits() & keep) | (1u64 << (PIECE_SHIFT - 1))),
        );
        (estrin(&coefficients, x - centre), covered)
    }
}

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
const LN_2_HI: f64 = 0.693_147_180_369_123_816_49;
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
            estrin(&splat_array(&EXP_TAYLOR), r) * scale
        },
        |i| x.lane(i).exp(),
    )
}

/// 2^k for k in `SCALE_EXPONENTS` (other k give some finite double, never read).
#[inline(always)]
fn two_to(k: i64) -> f64 {
    f64::from_bits(((k + EXPONENT_BIAS) as u64) << MANTISSA_BITS)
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
fn estrin<L: Lanes, const N: usize>(c: &[L; N], t: L) -> L {
    const {
        assert!(
            N >= 1 && N <= 1 << ESTRIN_LEVELS,
            "estrin takes 1 to 32 coefficients"
        )
    };
    let mut a = *c;
    let mut len = N;
    let mut power = t;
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
    // ESTRIN_LEVELS of them.
    level!();
    level!();
    level!();
    level!();
    level!();
    debug_assert_eq!(len, 1);
    a[0]
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// |a − b| in units of 2⁻⁵² relative to b.
    fn rel_eps(a: f64, b: f64) -> f64 {
        if a == b {
            return 0.0;
        }
        ((a - b) / (b.abs() * f64::EPSILON)).abs()
    }

    /// `powf(x, p)` raises x to the double nearest p, which is off p by `exponent_rounding`, so its
    /// result is off the exact power by |ln x| · that, relatively (in units of 2⁻⁵²).
    fn powf_slack(x: f64, exponent_rounding: f64) -> f64 {
        x.ln().abs() * exponent_rounding / f64::EPSILON
    }

    fn log_spread(lo: f64, hi: f64, n: usize) -> impl Iterator<Item = f64> {
        let (a, b) = (lo.ln(), hi.ln());
        (0..=n).map(move |i| (a + (b - a) * i as f64 / n as f64).exp())
    }

    /// The nearest doubles to 1.8, 0.7 and 0.2 are off by 4.4e-17, −4.4e-17 and 1.1e-17.
    const ROUNDING_1_8: f64 = 4.440892098500626e-17;
    const ROUNDING_0_7: f64 = 4.440892098500626e-17;
    const ROUNDING_0_2: f64 = 1.1102230246251565e-17;

    #[test]
    fn exp_agrees_with_libm_and_its_stated_accuracy() {
        // Against libm (within 1 of exact) over the whole fast range, densely where the law
        // evaluates it (the broadside Gaussian: −2 (α − π/2)² ∈ [−π²/2, 0]).
        let mut worst = 0.0f64;
        let n = 200_000;
        for i in 0..=n {
            for x in [
                -700.0 + 1400.0 * i as f64 / n as f64,
                -std::f64::consts::PI * std::f64::consts::PI / 2.0 * i as f64 / n as f64,
                1e-3 * (i as f64 / n as f64 - 0.5),
            ] {
                worst = worst.max(rel_eps(exp(x), x.exp()));
            }
        }
        assert!(worst <= 3.0, "worst {worst} × 2⁻⁵² against libm");
        // Exact values: e^0 = 1, and e^(k ln 2) = 2^k to within the reduction's rounding.
        assert_eq!(exp(0.0), 1.0);
        assert_eq!(exp(-0.0), 1.0);
        for k in [-1000, -600, -1, 1, 10, 700] {
            let x = k as f64 * std::f64::consts::LN_2;
            if x.abs() <= 700.0 {
                assert!(rel_eps(exp(x), 2f64.powi(k)) <= 3.0 + x.abs(), "k = {k}");
            }
        }
        // Outside the fast range: libm's bits.
        for x in [-745.0, -700.5, 709.0, f64::INFINITY, f64::NEG_INFINITY] {
            assert_eq!(exp(x).to_bits(), x.exp().to_bits(), "x = {x}");
        }
        assert!(exp(f64::NAN).is_nan());
    }

    #[test]
    fn four_lanes_give_each_lane_its_scalar_bits_whatever_its_lane_mates() {
        use crate::lanes::F64x4;
        // Inputs of every kind next to each other: fast paths, fallbacks (0, subnormal, out of
        // range, ∞, NaN), either branch of each fold.
        let inputs: Vec<f64> = [
            0.0,
            -0.0,
            1e-310,
            1e-200,
            1e-6,
            0.001,
            0.3,
            0.5,
            0.7,
            0.999,
            1.0,
            1.2,
            1.7,
            2.0,
            2.5,
            55.0,
            1e6,
            1e300,
            -0.4,
            -3.0,
            -700.0,
            -745.0,
            709.0,
            f64::INFINITY,
            f64::NAN,
        ]
        .into_iter()
        .chain((0..200).map(|i| (i as f64 * 0.618_033_988_75).fract() * 2.2 - 0.1))
        .collect();
        let n = inputs.len();
        for offset in 0..n {
            let at = |l: usize| inputs[(offset + l * 7) % n];
            let x = F64x4(std::array::from_fn(at));
            let y = F64x4(std::array::from_fn(|l| at(l).abs()));
            let lanes: [(&str, F64x4, fn(f64) -> f64); 6] = [
                ("x^0.2", POW_0_2.pow_lanes(y), |v| POW_0_2.pow(v.abs())),
                ("x^1.8", POW_1_8.pow_lanes(y), |v| POW_1_8.pow(v.abs())),
                ("x^0.7", POW_0_7.pow_lanes(y), |v| POW_0_7.pow(v.abs())),
                ("sin πy", sin_pi_lanes(x), sin_pi),
                ("exp", exp_lanes(-x), |v| exp(-v)),
                ("atan2", atan2_upper_lanes(y, y * y, x), |v| {
                    atan2_upper(v.abs(), v * v, v)
                }),
            ];
            for (what, got, scalar) in lanes {
                for l in 0..4 {
                    assert_eq!(
                        got.0[l].to_bits(),
                        scalar(at(l)).to_bits(),
                        "{what} at {}",
                        at(l)
                    );
                }
            }
            let (value, covered) = SIN_PI_POW_1_8.eval_lanes(y);
            for l in 0..4 {
                match SIN_PI_POW_1_8.eval(at(l).abs()) {
                    Some(v) => assert!(covered.lane(l) && value.0[l].to_bits() == v.to_bits()),
                    None => assert!(!covered.lane(l)),
                }
            }
            // Lanes on different kernels (θ1's and θ2's sines), in every pattern over the offsets.
            let table = |l: usize| {
                if (offset >> l) & 1 == 1 {
                    &SIN_PI_POW_1_8
                } else {
                    &SIN_2PI_POW_0_7
                }
            };
            let (value, covered) = PiecewiseSine::eval_lanes_from(table, y);
            for l in 0..4 {
                match table(l).eval(at(l).abs()) {
                    Some(v) => assert!(covered.lane(l) && value.0[l].to_bits() == v.to_bits()),
                    None => assert!(!covered.lane(l)),
                }
            }
        }
    }

    #[test]
    fn estrin_sums_every_coefficient_once() {
        // Σ (1 + i) t^i for lengths 1 to 32 (odd and even, each depth of the tree) against
        // Horner's rule, at a t where every term counts.
        fn check<const N: usize>() {
            let mut c = [0.0; N];
            for (i, ci) in c.iter_mut().enumerate() {
                *ci = 1.0 + i as f64;
            }
            let t = 0.5;
            let horner = c.iter().rev().fold(0.0, |acc, &ci| acc * t + ci);
            assert!((estrin(&c, t) - horner).abs() <= 1e-14 * horner, "N = {N}");
        }
        check::<1>();
        check::<2>();
        check::<3>();
        check::<5>();
        check::<8>();
        check::<9>();
        check::<16>();
        check::<17>();
        check::<18>();
        check::<20>();
        check::<31>();
        check::<32>();
    }

    #[test]
    fn exact_powers_come_back_within_the_stated_accuracy() {
        // (w^b)^(a/b) = w^a, within the module's stated accuracy, for w = c 2^i whose powers are
        // exact in doubles (c has at most five significant bits). The mantissas c are chosen so
        // that the binary exponents of w^b cover every residue j of a·e modulo b: each 2^(j/b) of
        // the tables is used.
        const MANTISSAS: [f64; 10] = [
            1.0, 1.125, 1.1875, 1.25, 1.375, 1.5, 1.5625, 1.625, 1.75, 1.875,
        ];
        fn residue(x: f64, numerator: i64, den: i64) -> i64 {
            let e = (x.to_bits() >> MANTISSA_BITS) as i64 - EXPONENT_BIAS;
            (numerator * e).rem_euclid(den)
        }
        let (mut fifths_0_2, mut fifths_1_8, mut tenths_0_7) =
            ([false; 5], [false; 5], [false; 10]);
        for i in -60..=40 {
            for c in MANTISSAS {
                let w = c * 2f64.powi(i);
                let within = |got: f64, want: f64, what: &str| {
                    assert!(
                        rel_eps(got, want) <= 4.5,
                        "{what}, w = {w}: {got} vs {want}"
                    )
                };
                let w5 = w.powi(5);
                within(POW_0_2.pow(w5), w, "(w⁵)^0.2");
                fifths_0_2[residue(w5, 1, 5) as usize] = true;
                let w10 = w.powi(10);
                if w10 <= 1.0 {
                    within(POW_1_8.pow(w5), w.powi(9), "(w⁵)^1.8");
                    within(POW_0_7.pow(w10), w.powi(7), "(w¹⁰)^0.7");
                    fifths_1_8[residue(w5, 9, 5) as usize] = true;
                    tenths_0_7[residue(w10, 7, 10) as usize] = true;
                }
            }
        }
        assert!(fifths_0_2.iter().all(|&u| u), "x^0.2: {fifths_0_2:?}");
        assert!(fifths_1_8.iter().all(|&u| u), "x^1.8: {fifths_1_8:?}");
        assert!(tenths_0_7.iter().all(|&u| u), "x^0.7: {tenths_0_7:?}");
    }

    #[test]
    fn powers_agree_with_powf_where_the_law_evaluates_them() {
        // Reynolds ratios from a crawl to far beyond 300 m/s; (2α/π)^1.8 and (2α/π − 1)^0.7 on
        // the unit interval, down to where the law's result no longer matters.
        let mut worst = [0.0f64; 3];
        for x in log_spread(1e-6, 1e6, 50_000) {
            let err = rel_eps(POW_0_2.pow(x), x.powf(0.2)) - powf_slack(x, ROUNDING_0_2);
            worst[0] = worst[0].max(err);
        }
        for x in log_spread(1e-30, 1.0, 50_000) {
            let err = rel_eps(POW_1_8.pow(x), x.powf(1.8)) - powf_slack(x, ROUNDING_1_8);
            worst[1] = worst[1].max(err);
            let err = rel_eps(POW_0_7.pow(x), x.powf(0.7)) - powf_slack(x, ROUNDING_0_7);
            worst[2] = worst[2].max(err);
        }
        // powf is within 1 of its own exact result; the kernels within 4 of theirs.
        assert!(
            worst.iter().all(|&w| w <= 5.0),
            "worst (x^0.2, x^1.8, x^0.7): {worst:?}"
        );
    }

    #[test]
    fn powers_outside_the_fast_path_are_powf() {
        for x in [0.0, 1e-310, 1e-200, f64::INFINITY] {
            assert_eq!(
                POW_1_8.pow(x).to_bits(),
                x.powf(1.8).to_bits(),
                "x^1.8 at {x:e}"
            );
        }
        assert!(POW_0_2.pow(f64::NAN).is_nan());
        assert!(POW_0_2.pow(-1.0).is_nan());
        assert_eq!(POW_0_7.pow(0.0), 0.0);
    }

    #[test]
    fn atan2_upper_agrees_with_atan2_over_the_half_plane() {
        let n = 100_000;
        let mut worst = 0.0f64;
        for scale in [1e-150, 1e-3, 1.0, 7.3e4, 1e150] {
            for i in 0..=n {
                let a = std::f64::consts::PI * i as f64 / n as f64;
                let (y, x) = (scale * a.sin().abs(), scale * a.cos());
                let (got, want) = (atan2_upper(y, y * y, x), y.atan2(x));
                worst = worst.max(rel_eps(got, want));
            }
        }
        assert!(worst <= 3.0, "worst relative error {worst} × 2⁻⁵²");
        // Near nose-first the angle keeps its relative precision.
        for a in [1e-300, 1e-100, 1e-12, 1e-6] {
            let (y, x) = (a, 1.0);
            assert!(
                rel_eps(atan2_upper(y, y * y, x), y.atan2(x)) <= 2.0,
                "α = {a:e}"
            );
        }
        // Edges: the axes, both signs of zero, and squares out of range.
        assert_eq!(atan2_upper(0.0, 0.0, 1.0), 0.0);
        assert_eq!(atan2_upper(0.0, 0.0, -1.0), std::f64::consts::PI);
        assert_eq!(atan2_upper(1.0, 1.0, 0.0), std::f64::consts::FRAC_PI_2);
        assert_eq!(atan2_upper(1.0, 1.0, -0.0), std::f64::consts::FRAC_PI_2);
        assert_eq!(atan2_upper(0.0, 0.0, -0.0), 0f64.atan2(-0.0));
        assert_eq!(atan2_upper(0.0, 0.0, 0.0), 0.0);
        assert_eq!(atan2_upper(1e-200, 1e-400, 3e-200), 1e-200f64.atan2(3e-200));
        assert!(atan2_upper(f64::NAN, f64::NAN, 1.0).is_nan());
    }

    #[test]
    fn piecewise_sines_cover_their_range_and_agree_with_the_power_then_the_sine() {
        // Each table has one piece per eighth of every binade from 2^low to 1.
        assert_eq!(
            SIN_PI_POW_1_8.pieces.len() as i64,
            -SIN_PI_POW_1_8.low_binade << PIECE_BITS
        );
        assert_eq!(
            SIN_2PI_POW_0_7.pieces.len() as i64,
            -SIN_2PI_POW_0_7.low_binade << PIECE_BITS
        );
        // Against sin_pi of the power kernels, each within a few 2⁻⁵² of exact: the error allowed
        // is a few 2⁻⁵² of |sin πy| plus as much of y's rounding as the sine passes on,
        // π y |cos πy| (large near its zeros, y = 1 for both and y = 1/2 for the second).
        let n = 200_000;
        let mut worst = [0.0f64; 2];
        for i in 0..n {
            // Log-spaced over [2⁻¹⁰, 1) and then uniform, to weigh every binade and the top one.
            let x = if i % 2 == 0 {
                (2f64.powi(-10).ln() * (1.0 - i as f64 / n as f64)).exp()
            } else {
                i as f64 / n as f64
            };
            let cases = [
                (SIN_PI_POW_1_8.eval(x), POW_1_8.pow(x)),
                (SIN_2PI_POW_0_7.eval(x), 2.0 * POW_0_7.pow(x)),
            ];
            for (k, (got, y)) in cases.into_iter().enumerate() {
                if x < 2f64.powi(-10) {
                    assert_eq!(got, None, "x = {x:e} is outside table {k}");
                    continue;
                }
                let got = got.unwrap_or_else(|| panic!("x = {x:e} is inside table {k}"));
                let want = sin_pi(y);
                let scale = want.abs() + PI * y * (PI * y).cos().abs();
                worst[k] = worst[k].max((got - want).abs() / (scale * f64::EPSILON));
            }
        }
        assert!(
            worst.iter().all(|&w| w <= 4.0),
            "worst errors (x^1.8, x^0.7 tables): {worst:?} × 2⁻⁵²"
        );
        // Outside the range: the caller's path.
        for x in [
            0.0,
            2f64.powi(-10) * (1.0 - f64::EPSILON),
            1.0,
            1.5,
            -0.5,
            f64::NAN,
        ] {
            assert_eq!(SIN_PI_POW_1_8.eval(x), None, "x = {x}");
            assert_eq!(SIN_2PI_POW_0_7.eval(x), None, "x = {x}");
        }
        assert!(SIN_PI_POW_1_8.eval(2f64.powi(-10)).is_some());
        assert!(SIN_PI_POW_1_8.eval(1.0 - f64::EPSILON / 2.0).is_some());
    }

    #[test]
    fn sin_pi_agrees_with_sin_and_folds_exactly() {
        let n = 200_000;
        let mut worst = 0.0f64;
        for i in 0..=n {
            let y = 2.0 * i as f64 / n as f64;
            let (got, want) = (sin_pi(y), (PI * y).sin());
            // Absolute, in units of 2⁻⁵²: sin(πy) near its zeros is dominated by π's rounding
            // in `PI * y`, not by the kernel.
            worst = worst.max((got - want).abs() / f64::EPSILON);
        }
        assert!(worst <= 4.0, "worst absolute error {worst} × 2⁻⁵²");
        // Relative accuracy near the zeros, where `sin(PI * y)` cannot judge: there
        // sin(πv) = πv − (πv)³/6 to within 10⁻¹⁹ relatively, with v the exact distance to the zero.
        let near_zero = |v: f64| PI * v - (PI * v).powi(3) / 6.0;
        for y in [1e-300, 1e-12, 1e-6] {
            assert!(rel_eps(sin_pi(y), near_zero(y)) <= 2.0, "sin(π·{y:e})");
            let below_one = 1.0 - y;
            let v = 1.0 - below_one; // exact
            assert!(
                rel_eps(sin_pi(below_one), near_zero(v)) <= 2.0,
                "sin(π(1 − {y:e}))"
            );
            let above_one = 1.0 + y;
            let v = above_one - 1.0; // exact
            assert!(
                rel_eps(sin_pi(above_one), -near_zero(v)) <= 2.0,
                "sin(π(1 + {y:e}))"
            );
        }
        assert_eq!(sin_pi(0.0), 0.0);
        assert_eq!(sin_pi(1.0), 0.0);
        assert_eq!(sin_pi(2.0), 0.0);
        assert!(rel_eps(sin_pi(0.5), 1.0) <= 1.0);
        assert!(rel_eps(sin_pi(1.5), -1.0) <= 1.0);
        assert_eq!(sin_pi(2.5), (PI * 2.5).sin());
    }
}

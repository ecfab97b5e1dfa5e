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

use crate::lanes::{lane_constants, splat_array, LaneMask, Lanes};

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
        self.pow_lanes_with(x, &splat_array(&self.mantissa_poly))
    }

    /// [`Self::pow_lanes`] with the mantissa polynomial given in lanes (`lane_constants!` of
    /// `mantissa_poly`: a table in memory rather than constants rebuilt before each use).
    #[inline(always)]
    pub fn pow_lanes_with<L: Lanes>(&self, x: L, mantissa_poly: &[L; N]) -> L {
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
            || estrin(mantissa_poly, m - L::splat(1.5)) * fraction * scale,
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
            sign * v * estrin(lane_constants!(L, SIN_PI_OVER_V), v * v)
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
            let base = z * estrin(lane_constants!(L, ATAN_OVER_Z), w - L::splat(0.5));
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
            estrin(lane_constants!(L, EXP_TAYLOR), r) * scale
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

#[cfg(test)]
#[path = "kernels_tests.rs"]
mod tests;

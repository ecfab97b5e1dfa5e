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
        // x = m · 2^e with m ∈ [1, 2); numerator · e = DEN · k + j, so
        // x^(numerator/DEN) = m^(numerator/DEN) · 2^(j/DEN) · 2^k.
        let bits = x.to_bits();
        let e = (bits >> MANTISSA_BITS) as i64 - EXPONENT_BIAS;
        let n = self.numerator * e;
        let (k, j) = (n.div_euclid(DEN as i64), n.rem_euclid(DEN as i64) as usize);
        if !((f64::MIN_POSITIVE..=f64::MAX).contains(&x) && SCALE_EXPONENTS.contains(&k)) {
            return x.powf(self.numerator as f64 / DEN as f64);
        }
        let m = f64::from_bits((bits & MANTISSA_MASK) | ONE_BITS);
        estrin(&self.mantissa_poly, m - 1.5) * self.two_to_fraction[j] * two_to(k)
    }
}

/// sin(πy) for y ∈ [0, 2] (other y go to `sin`): sin(πy) = −sin(π(y − 1)) and
/// sin(πv) = sin(π(1 − v)) fold y onto v ∈ [0, 1/2] without rounding (both differences are exact).
#[inline(always)]
pub fn sin_pi(y: f64) -> f64 {
    if !(0.0..=2.0).contains(&y) {
        return (std::f64::consts::PI * y).sin();
    }
    let (y1, sign) = if y > 1.0 { (y - 1.0, -1.0) } else { (y, 1.0) };
    let v = if y1 > 0.5 { 1.0 - y1 } else { y1 };
    sign * v * estrin(&SIN_PI_OVER_V, v * v)
}

/// atan2(y, x) ∈ [0, π] for y ≥ 0, given y² as well (the caller has it: y is a norm).
/// With z = min(y, |x|)/max(y, |x|), atan z = z · P(z²), and z² = min(y², x²)/max(y², x²) needs
/// no square root, so the polynomial need not wait for y's `sqrt` (only the final product does).
/// Both zero, subnormal or non-finite squares go to `atan2`.
#[inline(always)]
pub fn atan2_upper(y: f64, y_sq: f64, x: f64) -> f64 {
    let ax = x.abs();
    let x_sq = x * x;
    let steep = y > ax;
    let (num, den) = if steep { (x_sq, y_sq) } else { (y_sq, x_sq) };
    if !(f64::MIN_POSITIVE..=f64::MAX).contains(&den) {
        return y.atan2(x);
    }
    let w = num / den;
    let z = if steep { ax / y } else { y / ax };
    let base = z * estrin(&ATAN_OVER_Z, w - 0.5);
    match (steep, x >= 0.0) {
        (false, true) => base,
        (false, false) => std::f64::consts::PI - base,
        (true, true) => std::f64::consts::FRAC_PI_2 - base,
        (true, false) => std::f64::consts::FRAC_PI_2 + base,
    }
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
        let low_bits = ((self.low_binade + EXPONENT_BIAS) as u64) << MANTISSA_BITS;
        // The table has a piece for every 2^PIECE_BITS-th of each binade from 2^low to 1, so one
        // unsigned comparison rejects x < 2^low, x ≥ 1, negatives and NaN.
        let piece = (x.to_bits().wrapping_sub(low_bits) >> PIECE_SHIFT) as usize;
        if piece >= PIECES {
            return None;
        }
        // The centre keeps x's sign, exponent and top PIECE_BITS mantissa bits and sets the next
        // one; x − centre is exact (both lie in one binade).
        let keep = !((1u64 << PIECE_SHIFT) - 1);
        let centre = f64::from_bits((x.to_bits() & keep) | (1u64 << (PIECE_SHIFT - 1)));
        Some(estrin(&self.pieces[piece], x - centre))
    }
}

/// 2^k for k in `SCALE_EXPONENTS`.
#[inline(always)]
fn two_to(k: i64) -> f64 {
    f64::from_bits(((k + EXPONENT_BIAS) as u64) << MANTISSA_BITS)
}

/// Σ c_i t^i by Estrin's scheme: pairs c_2i + c_2i+1 t, then pairs of those in t², and so on.
/// The loops have constant trip counts and unroll into a tree of depth ⌈log₂ N⌉.
#[inline(always)]
fn estrin<const N: usize>(c: &[f64; N], t: f64) -> f64 {
    let mut a = *c;
    let mut len = N;
    let mut power = t;
    while len > 1 {
        let half = len / 2;
        for i in 0..half {
            a[i] = a[2 * i] + power * a[2 * i + 1];
        }
        if len % 2 == 1 {
            a[half] = a[len - 1];
        }
        len = half + len % 2;
        power *= power;
    }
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
    fn estrin_sums_every_coefficient_once() {
        // Σ (1 + i) t^i for lengths 1 to 18 (odd and even, each depth of the tree) against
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

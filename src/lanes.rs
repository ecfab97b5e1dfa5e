//! Ensemble lanes: the right-hand side and the stepper's arithmetic written once over a lane type,
//! so that one member (`f64`) and four members at once ([`F64x4`]) run the same IEEE operations
//! in the same order, lane by lane.
//!
//! Why this way rather than a SIMD crate: the lane type is a plain `[f64; 4]` whose operations
//! are written element by element. Compiled inside a `#[target_feature(enable = "avx2")]` entry
//! point ([`Avx2`]), LLVM turns each into one 256-bit instruction (`vaddpd`, `vmulpd`,
//! `vdivpd`, `vsqrtpd`, `vcmppd`, `vblendvpd`), all correctly rounded exactly like their scalar
//! forms; without it the same source still runs (two SSE2 instructions per operation, or
//! scalar code). Rust never contracts a multiply and an add into an FMA, and the AVX2 entry
//! points do not enable FMA, so no result depends on the CPU. `wide` picks its instructions by
//! compile-time target features (a build for the baseline x86-64 CPU would never use AVX2), and
//! `pulp` dispatches at run time too but brings its own type and operation set for what is here
//! about forty lines; `std::arch` intrinsics would add `unsafe` to every operation for the same
//! instructions. The one place that does use them is [`members_from_lanes`], the 4×4 transpose
//! that hands lane results back to members: LLVM does not find that shuffle from element-wise
//! code, and it moves bits without arithmetic, so it cannot change a result.
//!
//! Per-lane work that SIMD has no instruction for here (the kernels' table lookups, the exponent
//! bits of `exp`, `ln` and the powers, the rare libm fallbacks) goes through [`Lanes::from_fn`]
//! and [`Lanes::lane`], which is exact.

use std::ops::{Add, Div, Mul, Neg, Sub};

/// Number of members a lane register holds on AVX2 (four f64 in 256 bits).
pub const AVX2_WIDTH: usize = 4;

/// A mask of lanes (`bool` for one lane).
pub trait LaneMask: Copy {
    fn from_fn(f: impl FnMut(usize) -> bool) -> Self;
    fn lane(self, i: usize) -> bool;
    fn all(self) -> bool;
    fn any(self) -> bool;
    fn and(self, o: Self) -> Self;
    fn or(self, o: Self) -> Self;
    fn not(self) -> Self;
}

/// `WIDTH` members' values of one quantity. Every operation is the scalar IEEE operation applied
/// to each lane, so generic code gives each lane exactly the bits it gives a lone `f64`.
pub trait Lanes:
    Copy
    + 'static
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    type Mask: LaneMask;
    const WIDTH: usize;
    fn splat(x: f64) -> Self;
    fn from_fn(f: impl FnMut(usize) -> f64) -> Self;
    fn lane(self, i: usize) -> f64;
    fn sqrt(self) -> Self;
    fn abs(self) -> Self;
    /// `f64::max` per lane (a NaN loses to a number).
    fn max(self, o: Self) -> Self;
    /// `f64::min` per lane.
    fn min(self, o: Self) -> Self;
    fn lt(self, o: Self) -> Self::Mask;
    fn le(self, o: Self) -> Self::Mask;
    fn gt(self, o: Self) -> Self::Mask;
    fn ge(self, o: Self) -> Self::Mask;
    fn ne(self, o: Self) -> Self::Mask;
    /// `a` where the mask is set, else `b`.
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;

    /// The table `one` in every lane: `one` itself for one lane, `four` (the same constants, each
    /// in all four lanes: [`splat4`]) for four, read from memory where the arithmetic uses it.
    /// Write it [`lane_constants!`]. Why: LLVM materialises a splatted constant with a broadcast
    /// instruction before each use (AVX2 has no broadcasting operand), so a polynomial's
    /// coefficients cost one instruction each; from a table it cannot see into, each folds into
    /// its multiply or add as a memory operand.
    fn constants<const N: usize>(
        one: &'static [f64; N],
        four: &'static [F64x4; N],
    ) -> &'static [Self; N];

    /// A scalar function applied lane by lane (libm, rare fallbacks).
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        Self::from_fn(
            #[inline(always)]
            |i| f(self.lane(i)),
        )
    }
    /// `f64::clamp` per lane: below `lo` → `lo`, above `hi` → `hi`, NaN stays.
    #[inline(always)]
    fn clamp(self, lo: f64, hi: f64) -> Self {
        let (lo, hi) = (Self::splat(lo), Self::splat(hi));
        Self::select(self.lt(lo), lo, Self::select(self.gt(hi), hi, self))
    }
    /// `value` where `ok` is set; elsewhere `fallback` of that lane's index, called only for
    /// those lanes (the rare slow paths: libm on the lanes that need it, not on all four).
    #[inline(always)]
    fn patch(
        ok: Self::Mask,
        value: impl FnOnce() -> Self,
        fallback: impl Fn(usize) -> f64,
    ) -> Self {
        if ok.all() {
            value()
        } else {
            let v = if ok.any() { value() } else { Self::splat(0.0) };
            Self::from_fn(|i| if ok.lane(i) { v.lane(i) } else { fallback(i) })
        }
    }
    /// Where the mask is set `a()`, elsewhere `b()`, computing only the side some lane needs:
    /// one member takes one branch, as scalar code would, and four members take both only when
    /// they disagree (each lane's value is the same either way).
    #[inline(always)]
    fn branch(m: Self::Mask, a: impl FnOnce() -> Self, b: impl FnOnce() -> Self) -> Self {
        if m.all() {
            a()
        } else if !m.any() {
            b()
        } else {
            Self::select(m, a(), b())
        }
    }
}

impl LaneMask for bool {
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> bool) -> Self {
        f(0)
    }
    #[inline(always)]
    fn lane(self, _i: usize) -> bool {
        self
    }
    #[inline(always)]
    fn all(self) -> bool {
        self
    }
    #[inline(always)]
    fn any(self) -> bool {
        self
    }
    #[inline(always)]
    fn and(self, o: Self) -> Self {
        self & o
    }
    #[inline(always)]
    fn or(self, o: Self) -> Self {
        self | o
    }
    #[inline(always)]
    fn not(self) -> Self {
        !self
    }
}

impl Lanes for f64 {
    type Mask = bool;
    const WIDTH: usize = 1;
    #[inline(always)]
    fn constants<const N: usize>(
        one: &'static [f64; N],
        _four: &'static [F64x4; N],
    ) -> &'static [f64; N] {
        one
    }
    #[inline(always)]
    fn splat(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> f64) -> Self {
        f(0)
    }
    #[inline(always)]
    fn lane(self, _i: usize) -> f64 {
        self
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        f64::max(self, o)
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        f64::min(self, o)
    }
    #[inline(always)]
    fn lt(self, o: Self) -> bool {
        self < o
    }
    #[inline(always)]
    fn le(self, o: Self) -> bool {
        self <= o
    }
    #[inline(always)]
    fn gt(self, o: Self) -> bool {
        self > o
    }
    #[inline(always)]
    fn ge(self, o: Self) -> bool {
        self >= o
    }
    #[inline(always)]
    fn ne(self, o: Self) -> bool {
        self != o
    }
    #[inline(always)]
    fn select(m: bool, a: Self, b: Self) -> Self {
        if m {
            a
        } else {
            b
        }
    }
    #[inline(always)]
    fn clamp(self, lo: f64, hi: f64) -> Self {
        f64::clamp(self, lo, hi)
    }
}

/// `[f(0), f(1), f(2), f(3)]`, written out: `std::array::from_fn` is not always inlined, and a
/// lane operation that is not inlined into the AVX2 code runs without AVX2.
#[inline(always)]
fn four<T>(mut f: impl FnMut(usize) -> T) -> [T; AVX2_WIDTH] {
    [f(0), f(1), f(2), f(3)]
}

/// Four lanes' masks, each lane all ones (set) or all zeros, as a vector comparison leaves them:
/// comparisons, selects and the masks' logic then stay in vector registers (`vcmppd`,
/// `vblendvpd`, `vandpd`). As `[bool; 4]` every comparison was unpacked into bytes and every
/// select packed them back, about twenty scalar instructions each.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(C, align(32))]
pub struct Mask4([i64; AVX2_WIDTH]);

/// A lane of a [`Mask4`]: all ones for `true`.
#[inline(always)]
fn lane_mask(set: bool) -> i64 {
    -(set as i64)
}

impl Mask4 {
    /// The mask with lane i set where `set[i]`.
    #[inline(always)]
    pub fn new(set: [bool; AVX2_WIDTH]) -> Self {
        Mask4(four(
            #[inline(always)]
            |i| lane_mask(set[i]),
        ))
    }
}

impl LaneMask for Mask4 {
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> bool) -> Self {
        Mask4(four(
            #[inline(always)]
            |i| lane_mask(f(i)),
        ))
    }
    #[inline(always)]
    fn lane(self, i: usize) -> bool {
        self.0[i] != 0
    }
    #[inline(always)]
    fn all(self) -> bool {
        (self.0[0] & self.0[1] & self.0[2] & self.0[3]) != 0
    }
    #[inline(always)]
    fn any(self) -> bool {
        (self.0[0] | self.0[1] | self.0[2] | self.0[3]) != 0
    }
    #[inline(always)]
    fn and(self, o: Self) -> Self {
        Mask4(four(
            #[inline(always)]
            |i| self.0[i] & o.0[i],
        ))
    }
    #[inline(always)]
    fn or(self, o: Self) -> Self {
        Mask4(four(
            #[inline(always)]
            |i| self.0[i] | o.0[i],
        ))
    }
    #[inline(always)]
    fn not(self) -> Self {
        Mask4(four(
            #[inline(always)]
            |i| !self.0[i],
        ))
    }
}

/// Four members' values, one 256-bit register under AVX2.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C, align(32))]
pub struct F64x4(pub [f64; AVX2_WIDTH]);

macro_rules! lanewise_binary {
    ($trait:ident, $method:ident, $op:tt) => {
        impl $trait for F64x4 {
            type Output = F64x4;
            #[inline(always)]
            fn $method(self, o: F64x4) -> F64x4 {
                let (a, b) = (self.0, o.0);
                F64x4([a[0] $op b[0], a[1] $op b[1], a[2] $op b[2], a[3] $op b[3]])
            }
        }
    };
}
lanewise_binary!(Add, add, +);
lanewise_binary!(Sub, sub, -);
lanewise_binary!(Mul, mul, *);
lanewise_binary!(Div, div, /);

impl Neg for F64x4 {
    type Output = F64x4;
    #[inline(always)]
    fn neg(self) -> F64x4 {
        F64x4(four(
            #[inline(always)]
            |i| -self.0[i],
        ))
    }
}

macro_rules! lanewise_compare {
    ($method:ident, $op:tt) => {
        #[inline(always)]
        fn $method(self, o: Self) -> Mask4 {
            let (a, b) = (self.0, o.0);
            Mask4([
                lane_mask(a[0] $op b[0]),
                lane_mask(a[1] $op b[1]),
                lane_mask(a[2] $op b[2]),
                lane_mask(a[3] $op b[3]),
            ])
        }
    };
}

impl Lanes for F64x4 {
    type Mask = Mask4;
    const WIDTH: usize = AVX2_WIDTH;
    #[inline(always)]
    fn constants<const N: usize>(
        _one: &'static [f64; N],
        four: &'static [F64x4; N],
    ) -> &'static [F64x4; N] {
        // Opaque to the optimiser, so it loads the entries instead of rebuilding them.
        std::hint::black_box(four)
    }
    #[inline(always)]
    fn splat(x: f64) -> Self {
        F64x4([x; AVX2_WIDTH])
    }
    #[inline(always)]
    fn from_fn(f: impl FnMut(usize) -> f64) -> Self {
        F64x4(four(f))
    }
    #[inline(always)]
    fn lane(self, i: usize) -> f64 {
        self.0[i]
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        F64x4(four(
            #[inline(always)]
            |i| self.0[i].sqrt(),
        ))
    }
    #[inline(always)]
    fn abs(self) -> Self {
        F64x4(four(
            #[inline(always)]
            |i| self.0[i].abs(),
        ))
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        F64x4(four(
            #[inline(always)]
            |i| self.0[i].max(o.0[i]),
        ))
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        F64x4(four(
            #[inline(always)]
            |i| self.0[i].min(o.0[i]),
        ))
    }
    lanewise_compare!(lt, <);
    lanewise_compare!(le, <=);
    lanewise_compare!(gt, >);
    lanewise_compare!(ge, >=);
    lanewise_compare!(ne, !=);
    #[inline(always)]
    fn select(m: Mask4, a: Self, b: Self) -> Self {
        F64x4(four(
            #[inline(always)]
            // The sign bit decides, as `vblendvpd` does (a set lane is all ones).
            |i| if m.0[i] < 0 { a.0[i] } else { b.0[i] },
        ))
    }
}

/// Each constant of `c` in all four lanes, at compile time (the tables of [`lane_constants!`]).
pub const fn splat4<const N: usize>(c: [f64; N]) -> [F64x4; N] {
    let mut out = [F64x4([0.0; AVX2_WIDTH]); N];
    let mut i = 0;
    while i < N {
        out[i] = F64x4([c[i]; AVX2_WIDTH]);
        i += 1;
    }
    out
}

/// `lane_constants!(L, TABLE)`: the constant array `TABLE` (`[f64; N]`) in every lane of `L`,
/// through [`Lanes::constants`], its four-lane form built at compile time.
macro_rules! lane_constants {
    ($lanes:ty, $table:expr) => {
        <$lanes as $crate::lanes::Lanes>::constants(
            &$table,
            &const { $crate::lanes::splat4($table) },
        )
    };
}
pub(crate) use lane_constants;

/// Each constant of `c` in every lane (a loop: `array::map` is not always inlined).
#[inline(always)]
pub fn splat_array<L: Lanes, const N: usize>(c: &[f64; N]) -> [L; N] {
    let mut out = [L::splat(0.0); N];
    for i in 0..N {
        out[i] = L::splat(c[i]);
    }
    out
}

/// A 3-vector of lanes (x, y, z each a [`Lanes`] value): the right-hand side's vector algebra,
/// with the operation order written out (dot products left to right).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct V3<L> {
    pub x: L,
    pub y: L,
    pub z: L,
}

impl<L: Lanes> V3<L> {
    #[inline(always)]
    pub fn new(x: L, y: L, z: L) -> Self {
        V3 { x, y, z }
    }
    #[inline(always)]
    pub fn splat(v: [f64; 3]) -> Self {
        V3::new(L::splat(v[0]), L::splat(v[1]), L::splat(v[2]))
    }
    #[inline(always)]
    pub fn zeros() -> Self {
        V3::splat([0.0; 3])
    }
    #[inline(always)]
    pub fn dot(self, o: Self) -> L {
        self.x * o.x + self.y * o.y + self.z * o.z
    }
    #[inline(always)]
    pub fn norm_squared(self) -> L {
        self.dot(self)
    }
    #[inline(always)]
    pub fn norm(self) -> L {
        self.norm_squared().sqrt()
    }
    #[inline(always)]
    pub fn cross(self, o: Self) -> Self {
        V3::new(
            self.y * o.z - self.z * o.y,
            self.z * o.x - self.x * o.z,
            self.x * o.y - self.y * o.x,
        )
    }
    /// Each component times `s`.
    #[inline(always)]
    pub fn scale(self, s: L) -> Self {
        V3::new(self.x * s, self.y * s, self.z * s)
    }
    /// `a` where the mask is set, else `b`, per lane.
    #[inline(always)]
    pub fn select(m: L::Mask, a: Self, b: Self) -> Self {
        V3::new(
            L::select(m, a.x, b.x),
            L::select(m, a.y, b.y),
            L::select(m, a.z, b.z),
        )
    }
    /// [`Lanes::branch`] for vectors.
    #[inline(always)]
    pub fn branch(m: L::Mask, a: impl FnOnce() -> Self, b: impl FnOnce() -> Self) -> Self {
        if m.all() {
            a()
        } else if !m.any() {
            b()
        } else {
            V3::select(m, a(), b())
        }
    }
    /// One lane as a plain array.
    #[inline(always)]
    pub fn lane(self, i: usize) -> [f64; 3] {
        [self.x.lane(i), self.y.lane(i), self.z.lane(i)]
    }
}

impl<L: Lanes> Add for V3<L> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        V3::new(self.x + o.x, self.y + o.y, self.z + o.z)
    }
}
impl<L: Lanes> Sub for V3<L> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        V3::new(self.x - o.x, self.y - o.y, self.z - o.z)
    }
}
impl<L: Lanes> Neg for V3<L> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        V3::new(-self.x, -self.y, -self.z)
    }
}

/// Proof that this CPU has AVX2: only [`Avx2::detect`] makes one, so a function taking it may
/// call `#[target_feature(enable = "avx2")]` code.
#[derive(Debug, Clone, Copy)]
pub struct Avx2(());

impl Avx2 {
    /// `Some` when the CPU running this has AVX2 (checked at run time, cached by std).
    #[inline]
    pub fn detect() -> Option<Avx2> {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                return Some(Avx2(()));
            }
        }
        None
    }
}

/// Each lane's values, member-major: `out[l][i] = v[i].0[l]` (four members' states out of the
/// component-major lanes). Exact: it moves bits. With AVX2 each four components are one 4×4
/// transpose in registers (two unpacks and two permutes per pair of rows, `std::arch`: LLVM
/// keeps a plain transpose as a load and a store per value, ~2.5 instructions each with the
/// addressing); without, value by value.
#[inline]
pub fn members_from_lanes<const N: usize>(
    v: &[F64x4; N],
    out: [&mut [f64; N]; AVX2_WIDTH],
    avx2: Option<Avx2>,
) {
    #[cfg(target_arch = "x86_64")]
    if avx2.is_some() {
        // SAFETY: an `Avx2` exists only when the CPU has AVX2.
        unsafe { members_from_lanes_avx2(v, out) };
        return;
    }
    let _ = avx2;
    let mut out = out;
    for (i, vi) in v.iter().enumerate() {
        for (o, x) in out.iter_mut().zip(vi.0) {
            o[i] = x;
        }
    }
}

/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn members_from_lanes_avx2<const N: usize>(
    v: &[F64x4; N],
    mut out: [&mut [f64; N]; AVX2_WIDTH],
) {
    use std::arch::x86_64::{
        _mm256_load_pd, _mm256_permute2f128_pd, _mm256_storeu_pd, _mm256_unpackhi_pd,
        _mm256_unpacklo_pd,
    };
    let mut i = 0;
    while i + AVX2_WIDTH <= N {
        // SAFETY: `F64x4` is four f64 aligned to 32 bytes; each store writes out[l][i..i + 4],
        // inside the array since i + 4 ≤ N.
        unsafe {
            let a = _mm256_load_pd(v[i].0.as_ptr());
            let b = _mm256_load_pd(v[i + 1].0.as_ptr());
            let c = _mm256_load_pd(v[i + 2].0.as_ptr());
            let d = _mm256_load_pd(v[i + 3].0.as_ptr());
            // [a0 b0 a2 b2], [a1 b1 a3 b3], [c0 d0 c2 d2], [c1 d1 c3 d3].
            let (ab_even, ab_odd) = (_mm256_unpacklo_pd(a, b), _mm256_unpackhi_pd(a, b));
            let (cd_even, cd_odd) = (_mm256_unpacklo_pd(c, d), _mm256_unpackhi_pd(c, d));
            // Low halves together: lanes 0 and 1; high halves: lanes 2 and 3.
            let lanes = [
                _mm256_permute2f128_pd::<0x20>(ab_even, cd_even),
                _mm256_permute2f128_pd::<0x20>(ab_odd, cd_odd),
                _mm256_permute2f128_pd::<0x31>(ab_even, cd_even),
                _mm256_permute2f128_pd::<0x31>(ab_odd, cd_odd),
            ];
            for (o, lane) in out.iter_mut().zip(lanes) {
                _mm256_storeu_pd(o[i..i + AVX2_WIDTH].as_mut_ptr(), lane);
            }
        }
        i += AVX2_WIDTH;
    }
    while i < N {
        for (o, x) in out.iter_mut().zip(v[i].0) {
            o[i] = x;
        }
        i += 1;
    }
}

#[cfg(test)]
#[path = "lanes_tests.rs"]
mod tests;

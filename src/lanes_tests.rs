//! Tests of the lane types: each operation is the scalar one lane by lane, masks, branches and
//! patches.

use super::*;

#[test]
fn every_operation_is_the_scalar_one_lane_by_lane() {
    let a = F64x4([1.5, -0.0, f64::NAN, 3e300]);
    let b = F64x4([0.25, 0.0, 2.0, -3e300]);
    let check = |got: F64x4, f: &dyn Fn(f64, f64) -> f64| {
        for i in 0..4 {
            assert_eq!(got.0[i].to_bits(), f(a.0[i], b.0[i]).to_bits(), "lane {i}");
        }
    };
    check(a + b, &|x, y| x + y);
    check(a - b, &|x, y| x - y);
    check(a * b, &|x, y| x * y);
    check(a / b, &|x, y| x / y);
    check(-a, &|x, _| -x);
    check(a.sqrt(), &|x, _| x.sqrt());
    check(a.abs(), &|x, _| x.abs());
    check(a.max(b), &|x, y| x.max(y));
    check(a.min(b), &|x, y| x.min(y));
    check(a.clamp(-1.0, 1.0), &|x, _| x.clamp(-1.0, 1.0));
    assert_eq!(a.lt(b), Mask4::new([false, false, false, false]));
    assert_eq!(a.ge(b), Mask4::new([true, true, false, true]));
    assert_eq!(a.ne(b), Mask4::new([true, false, true, true]));
    let m = Mask4::new([true, false, true, false]);
    check(F64x4::select(m, a, b), &|x, y| {
        if x.is_nan() || x == 1.5 {
            x
        } else {
            y
        }
    });
}

#[test]
fn mask_logic_is_the_lanes_boolean_logic() {
    let sets = [
        [false; 4],
        [true; 4],
        [true, false, false, true],
        [false, true, true, false],
        [false, false, false, true],
    ];
    for a in sets {
        for b in sets {
            let (ma, mb) = (Mask4::new(a), Mask4::new(b));
            for i in 0..4 {
                assert_eq!(ma.and(mb).lane(i), a[i] & b[i]);
                assert_eq!(ma.or(mb).lane(i), a[i] | b[i]);
                assert_eq!(ma.not().lane(i), !a[i]);
                assert_eq!(Mask4::from_fn(|l| a[l]).lane(i), a[i]);
            }
            assert_eq!(ma.all(), a.iter().all(|&x| x));
            assert_eq!(ma.any(), a.iter().any(|&x| x));
        }
    }
}

#[test]
fn a_branch_computes_only_the_sides_some_lane_takes() {
    let calls = std::cell::Cell::new((0, 0));
    let a = || {
        calls.set((calls.get().0 + 1, calls.get().1));
        F64x4::splat(1.0)
    };
    let b = || {
        calls.set((calls.get().0, calls.get().1 + 1));
        F64x4::splat(2.0)
    };
    assert_eq!(
        F64x4::branch(Mask4::new([true; 4]), a, b),
        F64x4::splat(1.0)
    );
    assert_eq!(calls.get(), (1, 0));
    assert_eq!(
        F64x4::branch(Mask4::new([false; 4]), a, b),
        F64x4::splat(2.0)
    );
    assert_eq!(calls.get(), (1, 1));
    let mixed = F64x4::branch(Mask4::new([true, false, false, true]), a, b);
    assert_eq!(mixed, F64x4([1.0, 2.0, 2.0, 1.0]));
    assert_eq!(calls.get(), (2, 2));
}

#[test]
fn a_patch_calls_the_fallback_only_for_the_lanes_that_need_it() {
    let calls = std::cell::Cell::new(0);
    let x = F64x4([1.0, -1.0, 2.0, -2.0]);
    let fallback = |i: usize| {
        calls.set(calls.get() + 1);
        -x.0[i] * 10.0
    };
    let patched = F64x4::patch(x.gt(F64x4::splat(0.0)), || x.sqrt(), fallback);
    assert_eq!(patched, F64x4([1.0, 10.0, 2f64.sqrt(), 20.0]));
    assert_eq!(calls.get(), 2);
    assert_eq!(F64x4::patch(Mask4::new([true; 4]), || x, fallback), x);
    assert_eq!(calls.get(), 2);
    assert_eq!(f64::patch(false, || 1.0, |_| 5.0), 5.0);
    assert_eq!(f64::patch(true, || 1.0, |_| 5.0), 1.0);
}

#[test]
fn members_come_out_of_the_lanes_value_for_value() {
    // Every width from one component to past three full 4×4 blocks, so the tail after the
    // blocks is covered too; distinct values (with a NaN payload and a signed zero, which a
    // move must keep bit for bit) so that a swapped lane or component shows.
    fn check<const N: usize>(avx2: Option<Avx2>) {
        let value = |i: usize, l: usize| match (i, l) {
            (0, 1) => -0.0,
            (2, 3) => f64::from_bits(0x7ff8_0000_0000_0123),
            _ => (100 * i + l) as f64 + 0.25,
        };
        let v: [F64x4; N] = std::array::from_fn(|i| F64x4(std::array::from_fn(|l| value(i, l))));
        let mut out = [[7.0; N]; AVX2_WIDTH];
        members_from_lanes(&v, out.each_mut(), avx2);
        for (l, member) in out.iter().enumerate() {
            for (i, x) in member.iter().enumerate() {
                assert_eq!(
                    x.to_bits(),
                    value(i, l).to_bits(),
                    "N = {N}, lane {l}, component {i}"
                );
            }
        }
    }
    for avx2 in [None, Avx2::detect()] {
        check::<1>(avx2);
        check::<3>(avx2);
        check::<4>(avx2);
        check::<5>(avx2);
        check::<8>(avx2);
        check::<13>(avx2);
        check::<16>(avx2);
    }
}

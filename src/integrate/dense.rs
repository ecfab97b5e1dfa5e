//! Dense output: the continuous solution over one accepted step [t, t + h] as a function of
//! θ ∈ [0, 1], on which events are located. Each stepper has its own: the cubic Hermite spline
//! of an RK4 step, the 4th-order continuous extension of a DP5(4) step.

/// The continuous solution over one step.
pub trait DenseOutput<const N: usize> {
    /// Component `i` at θ.
    fn component(&self, theta: f64, i: usize) -> f64;

    /// The whole state at θ.
    #[inline]
    fn eval(&self, theta: f64) -> [f64; N] {
        let mut out = [0.0; N];
        for (i, o) in out.iter_mut().enumerate() {
            *o = self.component(theta, i);
        }
        out
    }
}

/// Cubic Hermite from end values and derivatives (RK4).
#[derive(Debug, Clone)]
pub struct Hermite<const N: usize> {
    pub y0: [f64; N],
    pub f0: [f64; N],
    pub y1: [f64; N],
    pub f1: [f64; N],
    /// Step size (s).
    pub h: f64,
}

impl<const N: usize> DenseOutput<N> for Hermite<N> {
    #[inline]
    fn component(&self, theta: f64, i: usize) -> f64 {
        let Hermite { y0, f0, y1, f1, h } = self;
        let t2 = theta * theta;
        let t3 = t2 * theta;
        let h00 = 2.0 * t3 - 3.0 * t2 + 1.0;
        let h10 = t3 - 2.0 * t2 + theta;
        let h01 = -2.0 * t3 + 3.0 * t2;
        let h11 = t3 - t2;
        h00 * y0[i] + h10 * h * f0[i] + h01 * y1[i] + h11 * h * f1[i]
    }
}

// Dense output coefficients of DP5(4) (Hairer's DOPRI5 contd5).
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

/// The Dormand-Prince 4th-order continuous extension (Hairer's `contd5` coefficients).
#[derive(Debug, Clone)]
pub struct DopriDense<const N: usize> {
    pub coeffs: [[f64; N]; 5],
}

impl<const N: usize> DopriDense<N> {
    /// The extension over the step [t, t + h] from `y0` to `y1` (as the step computed it) with
    /// stages `k` (`k[0]` = f(y0), `k[6]` = f(y1)).
    pub fn new(k: &[[f64; N]; 7], y0: &[f64; N], y1: &[f64; N], h: f64) -> DopriDense<N> {
        let mut r = [[0.0; N]; 5];
        for i in 0..N {
            let dy = y1[i] - y0[i];
            let bspl = h * k[0][i] - dy;
            r[0][i] = y0[i];
            r[1][i] = dy;
            r[2][i] = bspl;
            r[3][i] = dy - h * k[6][i] - bspl;
            r[4][i] = h
                * (D1 * k[0][i]
                    + D3 * k[2][i]
                    + D4 * k[3][i]
                    + D5 * k[4][i]
                    + D6 * k[5][i]
                    + D7 * k[6][i]);
        }
        DopriDense { coeffs: r }
    }
}

impl<const N: usize> DenseOutput<N> for DopriDense<N> {
    #[inline]
    fn component(&self, theta: f64, i: usize) -> f64 {
        let r = &self.coeffs;
        let s = 1.0 - theta;
        r[0][i] + theta * (r[1][i] + s * (r[2][i] + theta * (r[3][i] + s * r[4][i])))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hermite_reproduces_a_cubic() {
        // z(t) = 1 − 3t + t³ on [0, 1] (h = 1): Hermite is exact for cubics.
        let z = |t: f64| 1.0 - 3.0 * t + t * t * t;
        let dz = |t: f64| -3.0 + 3.0 * t * t;
        let interp = Hermite {
            y0: [z(0.0)],
            f0: [dz(0.0)],
            y1: [z(1.0)],
            f1: [dz(1.0)],
            h: 1.0,
        };
        for &th in &[0.1, 0.37, 0.9] {
            assert!((interp.component(th, 0) - z(th)).abs() < 1e-14);
        }
    }

    #[test]
    fn the_dopri_extension_of_a_linear_solution_is_that_line() {
        // y' = 2 (all stages 2): y(θ) = 1 + 2 h θ exactly, whatever the dense coefficients.
        let h = 0.5;
        let dense = DopriDense::new(&[[2.0]; 7], &[1.0], &[1.0 + 2.0 * h], h);
        for &th in &[0.0, 0.25, 0.8, 1.0] {
            assert!((dense.eval(th)[0] - (1.0 + 2.0 * h * th)).abs() < 1e-14);
        }
    }
}

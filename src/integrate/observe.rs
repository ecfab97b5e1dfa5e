//! Step observers: what sees the states of an integration as it goes.

/// Sees the state at t = 0, after every accepted step, and at the final crossing.
pub trait StepObserver<const N: usize> {
    fn observe(&mut self, t_s: f64, y: &[f64; N]);
}

/// The observer that records nothing.
impl<const N: usize> StepObserver<N> for () {
    #[inline]
    fn observe(&mut self, _t_s: f64, _y: &[f64; N]) {}
}

/// Records every observed state (the full-rate trajectory for MCAP), with optional decimation.
#[derive(Debug, Clone, Default)]
pub struct TrajectoryRecorder<const N: usize> {
    /// Keep one sample in `every` (1 = full rate); the last sample is always kept.
    pub every: usize,
    pub samples: Vec<(f64, [f64; N])>,
    seen: usize,
    pending: Option<(f64, [f64; N])>,
}

impl<const N: usize> TrajectoryRecorder<N> {
    pub fn new(every: usize) -> Self {
        TrajectoryRecorder {
            every: every.max(1),
            samples: Vec::new(),
            seen: 0,
            pending: None,
        }
    }
    /// The samples, with the final state kept even when decimation would drop it.
    pub fn finish(mut self) -> Vec<(f64, [f64; N])> {
        if let Some(p) = self.pending.take() {
            self.samples.push(p);
        }
        self.samples
    }
}

impl<const N: usize> StepObserver<N> for TrajectoryRecorder<N> {
    fn observe(&mut self, t_s: f64, y: &[f64; N]) {
        if self.seen.is_multiple_of(self.every) {
            self.samples.push((t_s, *y));
            self.pending = None;
        } else {
            self.pending = Some((t_s, *y));
        }
        self.seen += 1;
    }
}

/// A borrowed observer (the scalar driver's callers keep theirs).
impl<const N: usize, O: StepObserver<N> + ?Sized> StepObserver<N> for &mut O {
    #[inline]
    fn observe(&mut self, t_s: f64, y: &[f64; N]) {
        (**self).observe(t_s, y)
    }
}

/// An observer for some members only (the others record nothing).
impl<const N: usize, O: StepObserver<N>> StepObserver<N> for Option<O> {
    #[inline]
    fn observe(&mut self, t_s: f64, y: &[f64; N]) {
        if let Some(o) = self {
            o.observe(t_s, y)
        }
    }
}

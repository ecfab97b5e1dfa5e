use wavestrike::fixtures::*;
use wavestrike::integrate::*;
fn main() {
    let dy = d0_dynamics();
    for &s in &REFERENCE_SLOPES {
        let y0 = reference_initial_state(s, 0.0);
        let conv = integrate(
            &dy,
            y0,
            &PAPER_DEPTHS_M,
            &IntegratorSettings {
                rtol: 1e-12,
                atol: 1e-12,
                ..Default::default()
            },
            &stopping(),
            &mut (),
        );
        let rc: Vec<f64> = conv
            .crossings
            .iter()
            .map(|c| c.unwrap().drift_m())
            .collect();
        for rtol in [1e-7, 3e-8, 1e-8, 3e-9, 1e-9] {
            for atol_f in [1.0, 10.0, 100.0] {
                let s2 = IntegratorSettings {
                    rtol,
                    atol: rtol * atol_f,
                    ..Default::default()
                };
                let t0 = std::time::Instant::now();
                let mut o = integrate(&dy, y0, &PAPER_DEPTHS_M, &s2, &stopping(), &mut ());
                for _ in 0..9 {
                    o = integrate(&dy, y0, &PAPER_DEPTHS_M, &s2, &stopping(), &mut ());
                }
                let el = t0.elapsed() / 10;
                let err = o
                    .crossings
                    .iter()
                    .zip(&rc)
                    .map(|(c, r)| ((c.unwrap().drift_m() - r) / r).abs())
                    .fold(0.0, f64::max);
                println!(
                    "s {s} rtol {rtol:e} atol {:e}: acc {} rej {} evals {} {:?} maxrel {err:.2e}",
                    rtol * atol_f,
                    o.steps_accepted,
                    o.steps_rejected,
                    o.rhs_evaluations,
                    el
                );
            }
        }
    }
}

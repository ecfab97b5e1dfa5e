use wavestrike::fixtures::*;
use wavestrike::integrate::*;
fn main() {
    let dy = d0_dynamics();
    let y0 = reference_initial_state(1.0, 0.0);
    let mut rec = TrajectoryRecorder::new(1);
    let s = IntegratorSettings::default();
    let o = integrate(&dy, y0, &PAPER_DEPTHS_M, &s, &stopping(), &mut rec);
    println!(
        "{:?} steps {} rej {} evals {} t {}",
        o.stop_reason, o.steps_accepted, o.steps_rejected, o.rhs_evaluations, o.t_final_s
    );
    let samples = rec.finish();
    for (i, (t, y)) in samples.iter().enumerate() {
        if i % 100 == 0 {
            let d = dy.diagnostics(y);
            println!(
                "t {:.4} z {:.2} x {:.3} U {:.1} alpha {:.1}",
                t,
                y[2],
                y[0],
                d.speed_through_water_mps,
                d.attack_angle_rad.to_degrees()
            );
        }
    }
    for c in o.crossings.iter().flatten() {
        println!("H {} r {}", c.depth_m, c.drift_m());
    }
    for rtol in [1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-12] {
        let s = IntegratorSettings {
            rtol,
            atol: rtol,
            ..Default::default()
        };
        let t0 = std::time::Instant::now();
        let o = integrate(&dy, y0, &PAPER_DEPTHS_M, &s, &stopping(), &mut ());
        let el = t0.elapsed();
        println!(
            "rtol {rtol:e}: steps {} rej {} {:?} r {:?}",
            o.steps_accepted,
            o.steps_rejected,
            el,
            o.crossings
                .iter()
                .map(|c| c.unwrap().drift_m())
                .collect::<Vec<_>>()
        );
    }
}

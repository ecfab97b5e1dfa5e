//! The calibration report (markdown): every cell, the knobs, the bound the data sets, and the
//! paper's qualitative findings judged by the one rule set of [`crate::report::findings`].

use std::fmt::Write as _;

use crate::config::Sampling;
use crate::report::findings::check_run_findings;
use crate::report::findings_markdown;

use super::{data_conflicts, Outcome, Problem, Quantile};

/// The calibration report's label of a quantile (two decimals, so the columns line up).
fn quantile_label(q: Quantile) -> &'static str {
    match q {
        Quantile::Q05 => "q0.05",
        Quantile::Q50 => "q0.50",
        Quantile::Q95 => "q0.95",
    }
}

/// The calibration report (markdown).
pub fn report_markdown(problem: &Problem, outcome: &Outcome, calibrated_name: &str) -> String {
    let mut r = String::new();
    let c = &outcome.confirm;
    let w = problem.config.max_weight;
    let _ = writeln!(
        r,
        "# Calibration report: `{calibrated_name}` ({} knobs free)\n",
        outcome.freed.label()
    );
    let _ = writeln!(r, "{}\n", outcome.freed.report_intro());
    let _ = writeln!(
        r,
        "- Base pipeline: `{}` (sha256 `{}`)",
        problem.base.source_name,
        problem.base.hash()
    );
    let _ = writeln!(
        r,
        "- Reference: `{}` (sha256 `{}`): {} cells used, {} cells flagged inconsistent skipped",
        problem.reference_name,
        problem.reference_sha256,
        problem.reference.cells.len(),
        problem.reference.skipped_inconsistent
    );
    let _ = writeln!(r, "- Objective: e = |ln(model/reference)| per cell; J = mean(e) + {w} · max(e) minimised; an unreached depth counts as e = ln 100");
    let cfg = &problem.config;
    let _ = writeln!(r, "- Search: differential evolution (seed {}, population {}, {} generations) at I = {}, Nelder-Mead polish ({} evaluations at most) at I = {}, confirmation at the pipeline's ensemble; {} model runs in all\n", cfg.seed, if cfg.population == 0 { (4 * problem.knobs.len()).max(12) } else { cfg.population as usize }, cfg.generations, cfg.coarse_intervals, cfg.polish_evaluations, cfg.polish_intervals, outcome.evaluations);
    let _ = writeln!(r, "## Result\n");
    let _ = writeln!(
        r,
        "| | J | median cell error | max cell error |\n|---|---|---|---|"
    );
    let _ = writeln!(
        r,
        "| start (pipeline's own knobs) | {:.4} | ×{:.3} | ×{:.3} |",
        outcome.start.objective,
        outcome.start.median.exp(),
        outcome.start.max.exp()
    );
    let _ = writeln!(
        r,
        "| calibrated, coarse search (I = {}) | {:.4} | | |",
        cfg.coarse_intervals, outcome.coarse_objective
    );
    let _ = writeln!(
        r,
        "| calibrated, polish (I = {}) | {:.4} | | |",
        cfg.polish_intervals, outcome.polish_objective
    );
    let _ = writeln!(
        r,
        "| **calibrated, full ensemble** | **{:.4}** | **×{:.3}** | **×{:.3}** |\n",
        c.objective,
        c.median.exp(),
        c.max.exp()
    );
    let (median_target, max_target) = outcome.freed.targets();
    let median_ok = c.median <= median_target.ln();
    let max_ok = c.max <= max_target.ln();
    let _ = writeln!(
        r,
        "Targets: median ≤ ×{median_target} — {}; every cell within ×{max_target} — {}.\n",
        if median_ok {
            "**reached**"
        } else {
            "**not reached**"
        },
        if max_ok {
            "**reached**"
        } else {
            "**not reached**"
        }
    );
    let _ = writeln!(
        r,
        "## Knobs\n\n| knob | class | meaning | documented range | bounds | start | fitted |\n|---|---|---|---|---|---|---|"
    );
    for (k, v) in problem.knobs.iter().zip(&outcome.values) {
        let documented = k
            .info
            .documented
            .map_or("—".to_string(), |(lo, hi)| format!("[{lo}, {hi}]"));
        let _ = writeln!(
            r,
            "| `{}` | {} | {} | {documented} | [{}, {}] | {} | {v:.5} |",
            k.info.name,
            k.info.class.label(),
            k.info.note,
            k.lower,
            k.upper,
            k.start
        );
    }
    let _ = writeln!(r, "\nKnobs not listed keep the base pipeline's values.\n");
    let _ = writeln!(r, "## Every cell (full ensemble)\n\n| case | V (m/s) | n | σ | depth (m) | quantile | reference (m) | model (m) | model/ref | start model (m) |\n|---|---|---|---|---|---|---|---|---|---|");
    for (i, cell) in problem.reference.cells.iter().enumerate() {
        let m = c.model_m[i];
        let _ = writeln!(
            r,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            cell.case,
            cell.impact_speed_mps,
            cell.peakedness_n,
            cell.slope_sigma,
            cell.depth_m,
            quantile_label(cell.quantile),
            cell.value_m,
            m.map_or("unreached".into(), |v| format!("{v:.3}")),
            m.map_or("—".into(), |v| format!("{:.3}", v / cell.value_m)),
            outcome.start.model_m[i].map_or("unreached".into(), |v| format!("{v:.3}")),
        );
    }
    let _ = writeln!(
        r,
        "\nMedian |ln ratio| = {:.4} (×{:.3}); max = {:.4} (×{:.3}).\n",
        c.median,
        c.median.exp(),
        c.max,
        c.max.exp()
    );
    let s_max = problem.base.cases.iter().find_map(|k| match k.sampling {
        Sampling::Quadrature { s_max, .. } => Some(s_max),
        _ => None,
    });
    let _ = writeln!(r, "## The bound the data sets\n");
    let _ = writeln!(r, "The entry depends only on the impact speed V and the surface slope tan μ (no knob depends on n or σ), so all cells of one V and one depth sample a single function r(tan μ). Cases 1 and 2 share V and σ, and Case 3 shares V. If r rises with slope and a quantile q_p sits near r at the slope quantile tan μ_p (the slope distribution truncated at s_max and renormalised), then a cell at a smaller slope with a larger drift than another cannot both be matched: the best a model can do leaves both off by sqrt(ratio).\n");
    if let Some(s_max) = s_max {
        let conflicts = data_conflicts(&problem.reference, s_max);
        if conflicts.is_empty() {
            let _ = writeln!(r, "No such pair in this reference.\n");
        } else {
            let _ = writeln!(r, "| depth (m) | low-slope cell | tan μ | ref (m) | high-slope cell | tan μ | ref (m) | bound |\n|---|---|---|---|---|---|---|---|");
            for k in conflicts.iter().take(8) {
                let _ = writeln!(
                    r,
                    "| {} | case {} {} | {:.3} | {} | case {} {} | {:.3} | {} | ×{:.2} |",
                    k.low_slope.1,
                    k.low_slope.0,
                    k.low_slope.2.label(),
                    k.low_slope.3,
                    k.low_slope.4,
                    k.high_slope.0,
                    k.high_slope.2.label(),
                    k.high_slope.3,
                    k.high_slope.4,
                    k.factor
                );
            }
            let _ = writeln!(r, "\nSo no model whose drift rises with slope gets every cell within better than ×{:.2}: for the paper, Case 1 q0.05 at 12.2 m is 0.13 m at slope 0.045 while Case 2 q0.05 is 0.05 m at the larger slope 0.064. A model can only beat this bound with a drift that falls with slope there, which the same table contradicts elsewhere (the medians rise with slope).\n", conflicts[0].factor);
        }
    }
    let _ = writeln!(
        r,
        "## The paper's qualitative findings (model.md §5.3), from the calibrated run\n"
    );
    let found = check_run_findings(&outcome.confirm_pipeline, &outcome.confirm_run);
    r.push_str(&findings_markdown(&found));
    let _ = writeln!(r, "\nSensitivity (model.md §5.2): at ≥ 91.4 m a member near a switch between two tumbling branches can change branch with a knob's fourth significant digit, so quantiles there can move by a few per cent between the coarse, polish and full ensembles; the numbers above are those of the full ensemble.");
    r
}

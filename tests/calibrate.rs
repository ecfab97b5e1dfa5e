//! `wavestrike calibrate` end to end on a tiny problem, and the committed calibrated presets.

mod common;

use wavestrike::calibrate::{knob_value, KnobClass, KNOBS};
use wavestrike::config::Pipeline;

const TINY: &str = r#"
name = "tiny"
depths_m = [12.2, 50.0]
[ensemble]
intervals = 4
[[cases]]
name = "c1"
impact_speed_mps = 300.0
peakedness_n = 2.0
slope_sigma = 0.2
[calibration]
seed = 3
coarse_intervals = 4
polish_intervals = 4
population = 4
generations = 2
polish_evaluations = 6
[[calibration.knobs]]
name = "model.k_cm"
lower = 0.01
upper = 1.0
log_scale = true
[[calibration.knobs]]
name = "body.mass_kg"
lower = 900.0
upper = 950.0
"#;

const REFERENCE: &str =
    "case,impact_speed_mps,peakedness_n,slope_sigma,depth_m,q05_m,q50_m,q95_m,inconsistent
1,300,2,0.2,12.2,0.13,0.16,0.32,false
1,300,2,0.2,50.0,0.6,1.7,2.8,false
2,300,100,0.2,50.0,0.6,1.7,2.8,true
";

#[test]
fn cli_smoke_on_a_tiny_problem() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("tiny.toml");
    let r = dir.path().join("ref.csv");
    std::fs::write(&p, TINY).unwrap();
    std::fs::write(&r, REFERENCE).unwrap();
    let out = dir.path().join("tiny-calibrated.toml");
    let o = common::bin()
        .args([
            "calibrate",
            p.to_str().unwrap(),
            "--reference",
            r.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--threads",
            "2",
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(
        stderr.contains("DE generation 2/2") && stderr.contains("confirmation"),
        "{stderr}"
    );
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(
        text.starts_with("# tiny-calibrated: a CALIBRATED FIT"),
        "{text}"
    );
    let cal = Pipeline::from_toml(&text, "out").unwrap();
    let meta = cal
        .file
        .calibration
        .as_ref()
        .unwrap()
        .result
        .as_ref()
        .unwrap();
    assert_eq!(meta.cells, 6, "the flagged row is skipped");
    assert_eq!(meta.fit_knobs, vec!["model.k_cm".to_string()]);
    assert_eq!(meta.paper_bounded_knobs, vec!["body.mass_kg".to_string()]);
    assert!(meta.max_abs_log_error >= meta.median_abs_log_error);
    let m = cal.body.mass_kg;
    assert!((900.0..=950.0).contains(&m), "{m}");
    let report = std::fs::read_to_string(dir.path().join("tiny-calibrated.md")).unwrap();
    assert_eq!(
        report.matches("| 1 | 300 | 2 | 0.2 |").count(),
        6,
        "{report}"
    );
    assert!(report.contains("| 7 |"), "{report}");
    // Same seed, same files, whatever the thread count.
    let out1 = dir.path().join("again.toml");
    let o = common::bin()
        .args([
            "calibrate",
            p.to_str().unwrap(),
            "--reference",
            r.to_str().unwrap(),
            "--out",
            out1.to_str().unwrap(),
            "--name",
            "tiny-calibrated",
            "--threads",
            "1",
            "-q",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(std::fs::read_to_string(&out1).unwrap(), text);
}

#[test]
fn bad_calibration_section_is_bad_input_naming_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("tiny.toml");
    std::fs::write(&p, TINY.replace("upper = 950.0", "upper = 990.0")).unwrap();
    let o = common::bin()
        .args(["validate", p.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("calibration.knobs[1].upper"), "{e}");
}

/// The committed presets load as pipelines, are labelled as fits, and move knobs off D0.
#[test]
fn committed_calibrated_presets_are_valid_fits() {
    let d0 = Pipeline::embedded_default();
    for (file, freed) in [
        ("pipelines/wave-effect-paper-calibrated.toml", "all"),
        (
            "pipelines/wave-effect-paper-calibrated-paper-bounded.toml",
            "paper-bounded",
        ),
    ] {
        let p = Pipeline::from_path(&common::root().join(file)).unwrap();
        assert!(p.source_toml.contains("CALIBRATED FIT"), "{file}");
        let meta = p
            .file
            .calibration
            .as_ref()
            .and_then(|c| c.result.as_ref())
            .expect("result metadata");
        assert_eq!(meta.freed, freed);
        assert_eq!(meta.cells, 63);
        assert_eq!(p.cases.len(), 4);
        let moved = KNOBS
            .iter()
            .filter(|k| {
                (knob_value(&p, k.name).unwrap() - knob_value(&d0, k.name).unwrap()).abs() > 1e-9
            })
            .count();
        assert!(moved >= 2, "{file}: {moved} knobs differ from D0");
        if freed == "paper-bounded" {
            assert!(meta.fit_knobs.is_empty(), "{file}");
            for k in KNOBS.iter().filter(|k| k.class != KnobClass::PaperBounded) {
                assert_eq!(
                    knob_value(&p, k.name),
                    knob_value(&d0, k.name),
                    "{file}: {} must stay at D0",
                    k.name
                );
            }
        } else {
            assert!(!meta.fit_knobs.is_empty(), "{file}");
        }
    }
    // The default stays D0.
    assert_eq!(d0.file.model, wavestrike::model::ModelSwitches::default());
}

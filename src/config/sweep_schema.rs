//! `[sweep]` as written: the serde types of the section (grids, the template case), never mutated.
//! The expansion into cases is [`super::sweep`]'s; these types sit apart from it so that the
//! pipeline schema ([`super::schema`]) holds them without depending on the expansion, which
//! itself builds the schema's case type.

use serde::de::{self, MapAccess, SeqAccess, Visitor};
use serde::{Deserialize, Deserializer, Serialize};

/// Default of `[sweep] required_probability`.
pub const DEFAULT_REQUIRED_PROBABILITY: f64 = 0.95;
/// The sweepable case fields in expansion order (outermost first), with their name tags.
pub const SWEEP_FIELDS: [(&str, &str); 7] = [
    ("impact_speed_mps", "v"),
    ("slope_sigma", "s"),
    ("wind_speed_mps", "w"),
    ("peakedness_n", "n"),
    ("intervals", "i"),
    ("s_max", "smax"),
    ("monte_carlo_members", "mc"),
];

fn d_required() -> f64 {
    DEFAULT_REQUIRED_PROBABILITY
}

/// `{ start, stop, count }` or `{ start, stop, step }`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RangeSpec {
    pub start: f64,
    pub stop: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub count: Option<u32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub step: Option<f64>,
}

/// A grid as written: a list of values or a range.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Grid {
    List(Vec<f64>),
    Range(RangeSpec),
}

impl<'de> Deserialize<'de> for Grid {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Grid, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Grid;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str(
                    "a list of numbers or a table { start, stop, count } / { start, stop, step }",
                )
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Grid, A::Error> {
                let mut v = Vec::new();
                while let Some(x) = seq.next_element::<f64>()? {
                    v.push(x);
                }
                Ok(Grid::List(v))
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<Grid, A::Error> {
                RangeSpec::deserialize(de::value::MapAccessDeserializer::new(map)).map(Grid::Range)
            }
        }
        d.deserialize_any(V)
    }
}

/// `[sweep.base]`: the template case.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct SweepBase {
    pub impact_speed_mps: Option<f64>,
    pub slope_sigma: Option<f64>,
    pub wind_speed_mps: Option<f64>,
    pub peakedness_n: Option<f64>,
    pub intervals: Option<u32>,
    pub s_max: Option<f64>,
    pub monte_carlo_members: Option<u32>,
    pub seed: Option<u64>,
}

/// `[sweep]` as written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepConfig {
    #[serde(default)]
    pub base: SweepBase,
    pub impact_speed_mps: Option<Grid>,
    pub slope_sigma: Option<Grid>,
    pub wind_speed_mps: Option<Grid>,
    pub peakedness_n: Option<Grid>,
    pub intervals: Option<Grid>,
    pub s_max: Option<Grid>,
    pub monte_carlo_members: Option<Grid>,
    /// Depths of the run; replaces the top-level `depths_m` (give one or the other).
    pub depths_m: Option<Grid>,
    /// Probability P(r ≤ clearance radius) a depth must reach to count as cleared.
    #[serde(default = "d_required")]
    pub required_probability: f64,
}

impl SweepConfig {
    /// The grid given for `field`, if it is swept.
    pub(super) fn grid(&self, field: &str) -> Option<&Grid> {
        match field {
            "impact_speed_mps" => self.impact_speed_mps.as_ref(),
            "slope_sigma" => self.slope_sigma.as_ref(),
            "wind_speed_mps" => self.wind_speed_mps.as_ref(),
            "peakedness_n" => self.peakedness_n.as_ref(),
            "intervals" => self.intervals.as_ref(),
            "s_max" => self.s_max.as_ref(),
            "monte_carlo_members" => self.monte_carlo_members.as_ref(),
            _ => None,
        }
    }

    /// Whether `field` is swept (else it comes from `[sweep.base]` or the defaults).
    pub fn is_swept(&self, field: &str) -> bool {
        self.grid(field).is_some()
    }

    /// Key path of a case field of an expanded case, for validation messages.
    pub fn key_of(&self, field: &str) -> String {
        if self.is_swept(field) {
            format!("sweep.{field}")
        } else {
            format!("sweep.base.{field}")
        }
    }
}

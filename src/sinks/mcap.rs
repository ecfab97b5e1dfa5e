//! MCAP sink: every recorded trajectory at the integrator's rate, one file per case and shard
//! (`mcap/<case>.shard-K-of-N.mcap`), for Foxglove's 3D and Plot panels.
//!
//! Topics (one per quantity, never one per member; members are told apart by frame and entity
//! ids and by the `member` field):
//! - `/run` (`wavestrike.v1.RunInfo`, once at t = 0): run, case, body and member parameters.
//! - `/tf` (`foxglove.FrameTransform`): `world` → `member_<k>` (the body frame, x = tail → nose)
//!   at every sample; `world` is the earth frame E (z up, z = 0 the mean surface, origin at the
//!   impact point).
//! - `/body_state` (`wavestrike.v1.BodyState`): the flat per-sample state and diagnostics.
//! - `/scene` (`foxglove.SceneUpdate`): per member its body to scale (frame-locked to
//!   `member_<k>`), its wake line, its slanted sea surface at the impact point, and the
//!   requested depth planes; republished about [`WAKE_UPDATES`] times per member so the wake grows.
//! - `/crossings` (`wavestrike.v1.DepthCrossing`) and `/events` (`foxglove.Log`): depth crossings,
//!   stop reasons, quarantined (numerically failed) members.
//!
//! Time: simulated t maps to the fixed epoch [`SIM_EPOCH_UNIX_NS`] + t, rounded to the
//! nanosecond, so a file never depends on the wall clock. Every in-message timestamp equals its
//! log time (and publish time); messages of all members are merged in time order, and at equal
//! times a member's transform is written before anything that uses its frame.

use std::cmp::Reverse;
use std::collections::{BTreeMap, BinaryHeap};
use std::io::Write;
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use ::mcap::records::{MessageHeader, Metadata};
use ::mcap::Attachment;
use foxglove::messages as fg;
use foxglove::Encode;
use nalgebra::{UnitQuaternion, Vector3};
use serde::Serialize;

use super::atomic::AtomicFile;
use super::mcap_writer::{ChunkCompression, McapWriteOptions, McapWriter};
use super::proto;
use super::SinkError;
use crate::config::{McapCompression, Pipeline, Sampling};
use crate::model::dynamics::{orientation, Diagnostics, Dynamics, State};
use crate::pipeline::{CaseResult, MemberResult, RunResult, Shard};
use crate::slicing::DepthCrossing;

/// Sink name in the manifest timings (`sink:mcap`).
pub const SINK_NAME: &str = "mcap";
/// Directory of the MCAP files in an output directory.
pub const DIR: &str = crate::layout::MCAP_DIR;
/// Simulated t = 0 is 2000-01-01T00:00:00Z (Unix seconds): a fixed, documented epoch so the
/// files are reproducible and Foxglove shows plausible dates.
pub const SIM_EPOCH_UNIX_S: u32 = 946_684_800;
/// [`SIM_EPOCH_UNIX_S`] in nanoseconds (MCAP log times are Unix nanoseconds).
pub const SIM_EPOCH_UNIX_NS: u64 = SIM_EPOCH_UNIX_S as u64 * NS_PER_S;
/// The fixed frame every transform starts from: the earth frame E.
pub const WORLD_FRAME: &str = "world";
/// About this many `/scene` updates per member (the wake line grows at this rate; the body
/// itself follows `/tf` at full rate).
pub const WAKE_UPDATES: usize = 32;

const NS_PER_S: u64 = 1_000_000_000;
const PROTOBUF: &str = "protobuf";

/// The body frame id of member `k`.
pub fn member_frame(member: u32) -> String {
    format!("member_{member}")
}

/// Relative path of a case's file for a shard, e.g. `mcap/case1.shard-00000-of-00001.mcap`.
pub fn case_file(case_name: &str, shard: Shard) -> String {
    crate::layout::mcap_file_rel(case_name, shard)
}

/// MCAP log time (Unix ns) of simulated time `t_s` (negative or NaN clamps to the epoch).
pub fn log_time_ns(t_s: f64) -> u64 {
    SIM_EPOCH_UNIX_NS + (t_s.max(0.0) * 1e9).round() as u64
}

fn fg_time(ns: u64) -> fg::Timestamp {
    fg::Timestamp::new((ns / NS_PER_S) as u32, (ns % NS_PER_S) as u32)
}

fn pb_time(ns: u64) -> prost_types::Timestamp {
    prost_types::Timestamp {
        seconds: (ns / NS_PER_S) as i64,
        nanos: (ns % NS_PER_S) as i32,
    }
}

/// What one written file holds.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct McapFileStats {
    /// Path relative to the output directory.
    pub file: String,
    pub messages: u64,
    pub bytes: u64,
}

/// Write one file per case of `result` under `root`, in parallel over cases; each file's bytes
/// depend only on the pipeline and its results. Returns the files in case order, or the error of
/// the first failing case in case order.
///
/// The cases are taken largest first (by recorded samples) from one shared queue, so that the
/// files are spread evenly over the threads: with four paper cases on two threads, rayon's
/// split halves put the two largest on one thread and left the other idle for ~15%.
pub fn write_run(
    root: &Path,
    pipeline: &Pipeline,
    result: &RunResult,
) -> Result<Vec<McapFileStats>, SinkError> {
    let dynamics = Dynamics::new(&pipeline.body, &pipeline.model);
    let write_one = |ci: usize| -> Result<(String, u64, AtomicFile), SinkError> {
        let case = &result.cases[ci];
        let rel = case_file(&case.case.name, result.shard);
        let path = root.join(&rel);
        let file = AtomicFile::create(&path)?;
        let input = CaseInput {
            pipeline,
            dynamics: &dynamics,
            shard: result.shard,
            case_index: ci,
            case,
        };
        let (file, messages) = write_case(file, &path, &input)?;
        Ok((rel, messages, file))
    };
    // Sync and rename on a thread of its own, so that waiting for the disk overlaps the next
    // case's encoding and compression.
    let commit = |(rel, messages, file): (String, u64, AtomicFile)| {
        let final_path = file.commit()?;
        let bytes = std::fs::metadata(&final_path)
            .map_err(|e| SinkError::io(&final_path, e))?
            .len();
        Ok(McapFileStats {
            file: rel,
            messages,
            bytes,
        })
    };
    let samples = |ci: usize| -> usize {
        result.cases[ci]
            .members
            .iter()
            .map(|m| m.trajectory.as_ref().map_or(0, |t| t.len()))
            .sum()
    };
    let mut order: Vec<usize> = (0..result.cases.len()).collect();
    order.sort_by_key(|&ci| (Reverse(samples(ci)), ci));
    let next = AtomicUsize::new(0);
    let done: Vec<Mutex<Option<Result<McapFileStats, SinkError>>>> =
        order.iter().map(|_| Mutex::new(None)).collect();
    let store = |ci: usize, outcome| {
        *done[ci].lock().unwrap_or_else(|e| e.into_inner()) = Some(outcome);
    };
    let workers = rayon::current_num_threads().min(order.len());
    std::thread::scope(|committers| {
        rayon::scope(|scope| {
            for _ in 0..workers {
                scope.spawn(|_| loop {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    let Some(&ci) = order.get(k) else { break };
                    match write_one(ci) {
                        Ok(written) => {
                            committers.spawn(move || store(ci, commit(written)));
                        }
                        Err(e) => store(ci, Err(e)),
                    }
                });
            }
        });
    });
    done.into_iter()
        .map(|slot| {
            slot.into_inner()
                .unwrap_or_else(|e| e.into_inner())
                .expect("every case is taken from the queue")
        })
        .collect()
}

/// Everything one case's file is made of.
pub struct CaseInput<'a> {
    pub pipeline: &'a Pipeline,
    /// The model, for the run info's inertias (the per-sample diagnostics come recorded with
    /// the trajectories).
    pub dynamics: &'a Dynamics,
    pub shard: Shard,
    pub case_index: usize,
    pub case: &'a CaseResult,
}

/// Channel ids.
#[derive(Debug, Clone, Copy)]
struct Channels {
    run: u16,
    tf: u16,
    body_state: u16,
    scene: u16,
    events: u16,
    crossings: u16,
}

/// The writer with per-channel sequence numbers.
struct Out<W: Write> {
    writer: McapWriter<W>,
    /// Next sequence number, indexed by channel id.
    seq: Vec<u32>,
}

impl<W: Write> Out<W> {
    /// Write `msg` (encoded straight into the open chunk) with log time = publish time = `ns`.
    fn put(&mut self, channel: u16, ns: u64, msg: &impl prost::Message) -> Result<(), SinkError> {
        let c = channel as usize;
        if self.seq.len() <= c {
            self.seq.resize(c + 1, 0);
        }
        let header = MessageHeader {
            channel_id: channel,
            sequence: self.seq[c],
            log_time: ns,
            publish_time: ns,
        };
        self.seq[c] = self.seq[c].wrapping_add(1);
        self.writer.write_message(&header, msg)
    }
}

/// One step of a member's timeline.
#[derive(Debug, Clone, Copy)]
enum ItemKind {
    /// Sample i: transform, body state, and (every `wake_every`) a scene update.
    Sample(u32),
    /// Crossing of depth index d.
    Crossing(u16),
    /// End of the member: stop reason (and quarantine when it failed).
    Stop,
}

#[derive(Debug, Clone, Copy)]
struct Item {
    ns: u64,
    kind: ItemKind,
}

/// A member's messages, prepared once (the templates are mutated in place per sample so the
/// hot loop allocates nothing).
struct Track<'a> {
    member: &'a MemberResult,
    /// The finite prefix of the recorded trajectory (a failed member may end in a non-finite state).
    samples: &'a [(f64, State)],
    /// The diagnostics recorded with each of `samples`.
    diagnostics: &'a [Diagnostics],
    items: Vec<Item>,
    next: usize,
    wake_every: usize,
    /// `member_<k>`.
    frame_id: String,
    tf: fg::FrameTransform,
    state: proto::BodyState,
}

impl<'a> Track<'a> {
    fn new(member: &'a MemberResult) -> Track<'a> {
        let (samples, diagnostics) = member
            .trajectory
            .as_deref()
            .map(|t| t.finite())
            .unwrap_or((&[], &[]));
        let n = samples.len();
        let mut items = Vec::with_capacity(n + member.crossings.len() + 1);
        // Crossings in time order, each after the samples at or before it (its frame's transform
        // is then already published).
        let mut crossings: Vec<(usize, &DepthCrossing)> = if n > 0 {
            member
                .crossings
                .iter()
                .enumerate()
                .filter_map(|(d, c)| c.as_ref().map(|c| (d, c)))
                .filter(|(_, c)| c.t_s.is_finite() && c.state.iter().all(|v| v.is_finite()))
                .collect()
        } else {
            Vec::new()
        };
        crossings.sort_by(|a, b| a.1.t_s.total_cmp(&b.1.t_s).then(a.0.cmp(&b.0)));
        let mut ci = 0;
        for (i, (t, _)) in samples.iter().enumerate() {
            while ci < crossings.len() && crossings[ci].1.t_s < *t {
                items.push(Item {
                    ns: log_time_ns(crossings[ci].1.t_s),
                    kind: ItemKind::Crossing(crossings[ci].0 as u16),
                });
                ci += 1;
            }
            items.push(Item {
                ns: log_time_ns(*t),
                kind: ItemKind::Sample(i as u32),
            });
        }
        for &(d, c) in &crossings[ci..] {
            items.push(Item {
                ns: log_time_ns(c.t_s),
                kind: ItemKind::Crossing(d as u16),
            });
        }
        let last_ns = items.last().map(|i| i.ns).unwrap_or(SIM_EPOCH_UNIX_NS);
        let recorded = n > 0;
        if recorded || member.stop_reason.is_quarantined() {
            items.push(Item {
                ns: log_time_ns(member.t_final_s).max(last_ns),
                kind: ItemKind::Stop,
            });
        }
        // Rounding to ns is monotone, so the items are in non-decreasing time order.
        debug_assert!(items.windows(2).all(|w| w[0].ns <= w[1].ns));
        let frame_id = member_frame(member.member.index);
        Track {
            member,
            samples,
            diagnostics,
            items,
            next: 0,
            wake_every: n.div_ceil(WAKE_UPDATES).max(1),
            tf: fg::FrameTransform {
                timestamp: None,
                parent_frame_id: WORLD_FRAME.to_string(),
                child_frame_id: frame_id.clone(),
                translation: None,
                rotation: None,
            },
            state: proto::BodyState {
                member: member.member.index,
                ..Default::default()
            },
            frame_id,
        }
    }

    fn is_scene_sample(&self, i: usize) -> bool {
        i.is_multiple_of(self.wake_every) || i + 1 == self.samples.len()
    }
}

/// Half the side of the square depth planes, in deepest requested depths (docs/mcap.md): the
/// smoke run's drifts (up to 171 m at 91.4 m) stay within twice the deepest depth.
pub const DEPTH_PLANE_HALF_PER_DEEPEST_DEPTH: f64 = 2.0;
/// Margin of the depth planes and half side of the sea-surface patch, in body lengths.
pub const SCENE_MARGIN_BODY_LENGTHS: f64 = 5.0;
/// Smallest half side of the depth planes (m), so shallow pipelines still show a readable plane.
pub const MIN_DEPTH_PLANE_HALF_M: f64 = 25.0;
/// Smallest half side of the sea-surface patch (m).
pub const MIN_SURFACE_HALF_M: f64 = 10.0;

/// Geometry shared by every scene update of a case.
///
/// A function of the pipeline alone (depths and body), never of the members a file holds, so a
/// `/scene` message is the same whichever shard writes it.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneGeometry {
    pub body_length_m: f64,
    pub body_diameter_m: f64,
    pub cm_cv_offset_m: f64,
    /// Half the side of the square depth planes (m).
    pub plane_half_m: f64,
    /// Half the side of the sea-surface patch (m).
    pub surface_half_m: f64,
    pub depths_m: Vec<f64>,
}

impl SceneGeometry {
    /// Depth planes of half side max(2 H_max + 5 L, 25 m) and a surface patch of half side
    /// max(5 L, 10 m), for the deepest requested depth H_max and the body length L.
    pub fn of_pipeline(pl: &Pipeline) -> SceneGeometry {
        let b = &pl.body;
        let depths_m = pl.depths_m().to_vec();
        let deepest_m = depths_m.iter().copied().fold(0.0_f64, f64::max);
        let margin_m = SCENE_MARGIN_BODY_LENGTHS * b.length_m;
        SceneGeometry {
            body_length_m: b.length_m,
            body_diameter_m: b.diameter_m,
            cm_cv_offset_m: b.cm_cv_offset_m,
            plane_half_m: (DEPTH_PLANE_HALF_PER_DEEPEST_DEPTH * deepest_m + margin_m)
                .max(MIN_DEPTH_PLANE_HALF_M),
            surface_half_m: margin_m.max(MIN_SURFACE_HALF_M),
            depths_m,
        }
    }
}

fn color(r: f64, g: f64, b: f64, a: f64) -> Option<fg::Color> {
    Some(fg::Color { r, g, b, a })
}

fn fg_quat(q: &UnitQuaternion<f64>) -> Option<fg::Quaternion> {
    Some(fg::Quaternion {
        x: q.i,
        y: q.j,
        z: q.k,
        w: q.w,
    })
}

fn pose(x: f64, y: f64, z: f64, q: &UnitQuaternion<f64>) -> Option<fg::Pose> {
    Some(fg::Pose {
        position: Some(fg::Vector3 { x, y, z }),
        orientation: fg_quat(q),
    })
}

fn entity(ns: u64, frame_id: &str, id: String, frame_locked: bool) -> fg::SceneEntity {
    fg::SceneEntity {
        timestamp: Some(fg_time(ns)),
        frame_id: frame_id.to_string(),
        id,
        lifetime: None,
        frame_locked,
        ..Default::default()
    }
}

/// The scene of one member at sample `i`: body, wake so far, its sea surface, the depth planes.
fn scene_update(geo: &SceneGeometry, track: &Track, i: usize, ns: u64) -> fg::SceneUpdate {
    let k = track.member.member.index;
    let frame = &track.frame_id;
    // The body: a cylinder (tail 80 %) and a nose cone (20 %) along body x, to scale, centred on
    // the centre of volume, which lies cm_cv_offset_m behind the centre of mass (frame origin).
    let along_x = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::FRAC_PI_2);
    let (l, d) = (geo.body_length_m, geo.body_diameter_m);
    let centre = -geo.cm_cv_offset_m;
    let tail_len = 0.8 * l;
    let nose_len = l - tail_len;
    let mut body = entity(ns, frame, format!("member_{k}/body"), true);
    body.cylinders = vec![
        fg::CylinderPrimitive {
            pose: pose(centre - 0.5 * l + 0.5 * tail_len, 0.0, 0.0, &along_x),
            size: Some(fg::Vector3 {
                x: d,
                y: d,
                z: tail_len,
            }),
            bottom_scale: 1.0,
            top_scale: 1.0,
            color: color(0.35, 0.38, 0.42, 1.0),
        },
        fg::CylinderPrimitive {
            pose: pose(centre + 0.5 * l - 0.5 * nose_len, 0.0, 0.0, &along_x),
            size: Some(fg::Vector3 {
                x: d,
                y: d,
                z: nose_len,
            }),
            bottom_scale: 1.0,
            top_scale: 0.0,
            color: color(0.85, 0.25, 0.2, 1.0),
        },
    ];
    body.metadata = vec![fg::KeyValuePair {
        key: "member".into(),
        value: k.to_string(),
    }];

    // The wake: the path of the centre of mass so far, every wake_every-th sample plus this one.
    let mut wake = entity(ns, WORLD_FRAME, format!("member_{k}/wake"), false);
    let mut points: Vec<fg::Point3> = track.samples[..=i]
        .iter()
        .step_by(track.wake_every)
        .map(|(_, y)| fg::Point3 {
            x: y[0],
            y: y[1],
            z: y[2],
        })
        .collect();
    if !i.is_multiple_of(track.wake_every) {
        let y = &track.samples[i].1;
        points.push(fg::Point3 {
            x: y[0],
            y: y[1],
            z: y[2],
        });
    }
    wake.lines = vec![fg::LinePrimitive {
        r#type: fg::line_primitive::Type::LineStrip as i32,
        pose: pose(0.0, 0.0, 0.0, &UnitQuaternion::identity()),
        thickness: 2.0,
        scale_invariant: true,
        points,
        color: color(1.0, 0.75, 0.1, 1.0),
        ..Default::default()
    }];

    // The member's sea surface at the impact point: inclined by μ, steepest ascent along the
    // azimuth ψ, so its upward normal is (−sin μ cos ψ, −sin μ sin ψ, cos μ).
    let (mu, psi) = (
        track.member.member.inclination_rad,
        track.member.member.azimuth_rad,
    );
    let tilt = UnitQuaternion::from_axis_angle(
        &nalgebra::Unit::new_normalize(Vector3::new(psi.sin(), -psi.cos(), 0.0)),
        mu,
    );
    let mut surface = entity(ns, WORLD_FRAME, format!("member_{k}/surface"), false);
    surface.cubes = vec![fg::CubePrimitive {
        pose: pose(0.0, 0.0, 0.0, &tilt),
        size: Some(fg::Vector3 {
            x: 2.0 * geo.surface_half_m,
            y: 2.0 * geo.surface_half_m,
            z: 0.01,
        }),
        color: color(0.2, 0.55, 0.9, 0.45),
    }];

    let mut entities = vec![body, wake, surface];
    for (di, &h) in geo.depths_m.iter().enumerate() {
        let mut plane = entity(ns, WORLD_FRAME, format!("depth/{di}"), false);
        let identity = UnitQuaternion::identity();
        plane.cubes = vec![fg::CubePrimitive {
            pose: pose(0.0, 0.0, -h, &identity),
            size: Some(fg::Vector3 {
                x: 2.0 * geo.plane_half_m,
                y: 2.0 * geo.plane_half_m,
                z: 0.01,
            }),
            color: color(0.3, 0.8, 0.6, 0.12),
        }];
        plane.texts = vec![fg::TextPrimitive {
            pose: pose(geo.plane_half_m, 0.0, -h, &identity),
            billboard: true,
            font_size: 14.0,
            scale_invariant: true,
            color: color(0.3, 0.8, 0.6, 1.0),
            text: format!("H = {h} m"),
        }];
        entities.push(plane);
    }
    fg::SceneUpdate {
        deletions: Vec::new(),
        entities,
    }
}

/// Fill the member's body-state template for sample `(t, y)` with the diagnostics `d` recorded
/// there. Derived quantities are narrowed to f32 on purpose (see body_state.proto).
fn fill_state(s: &mut proto::BodyState, d: &Diagnostics, t: f64, y: &State, ns: u64) {
    let q = orientation(y);
    let (roll, pitch, yaw) = q.euler_angles();
    s.timestamp = Some(pb_time(ns));
    s.t_s = t;
    s.x_m = y[0];
    s.y_m = y[1];
    s.z_m = y[2];
    s.vx_mps = y[3];
    s.vy_mps = y[4];
    s.vz_mps = y[5];
    s.qw = q.w;
    s.qx = q.i;
    s.qy = q.j;
    s.qz = q.k;
    s.wx_radps = y[10];
    s.wy_radps = y[11];
    s.wz_radps = y[12];
    s.depth_m = -y[2] as f32;
    s.r_m = y[0].hypot(y[1]) as f32;
    s.speed_mps = (y[3] * y[3] + y[4] * y[4] + y[5] * y[5]).sqrt() as f32;
    s.speed_through_water_mps = d.speed_through_water_mps as f32;
    s.pitch_down_deg = pitch.to_degrees() as f32;
    s.yaw_deg = yaw.to_degrees() as f32;
    s.roll_deg = roll.to_degrees() as f32;
    s.attack_angle_deg = d.attack_angle_rad.to_degrees() as f32;
    s.reynolds = d.reynolds as f32;
    s.omega_param = d.omega_param as f32;
    s.cd = d.coefficients.cd as f32;
    s.cl = d.coefficients.cl as f32;
    s.cm = d.coefficients.cm as f32;
    s.drag_x_n = d.drag_n.x as f32;
    s.drag_y_n = d.drag_n.y as f32;
    s.drag_z_n = d.drag_n.z as f32;
    s.drag_magnitude_n = d.drag_n.norm() as f32;
    s.lift_x_n = d.lift_n.x as f32;
    s.lift_y_n = d.lift_n.y as f32;
    s.lift_z_n = d.lift_n.z as f32;
    s.lift_magnitude_n = d.lift_n.norm() as f32;
    s.weight_buoyancy_z_n = d.weight_buoyancy_n.z as f32;
    s.hydro_torque_x_nm = d.hydro_torque_nm.x as f32;
    s.hydro_torque_y_nm = d.hydro_torque_nm.y as f32;
    s.hydro_torque_z_nm = d.hydro_torque_nm.z as f32;
    s.buoyancy_torque_x_nm = d.buoyancy_torque_nm.x as f32;
    s.buoyancy_torque_y_nm = d.buoyancy_torque_nm.y as f32;
    s.buoyancy_torque_z_nm = d.buoyancy_torque_nm.z as f32;
}

/// Top-level fields of a serializable config piece as strings (JSON for non-strings).
fn json_fields<T: Serialize>(value: &T) -> BTreeMap<String, String> {
    let mut out = BTreeMap::new();
    match serde_json::to_value(value) {
        Ok(serde_json::Value::Object(map)) => {
            for (k, v) in map {
                let s = match v {
                    serde_json::Value::String(s) => s,
                    other => other.to_string(),
                };
                out.insert(k, s);
            }
        }
        Ok(other) => {
            out.insert("value".into(), other.to_string());
        }
        Err(e) => {
            out.insert("serialization_error".into(), e.to_string());
        }
    }
    out
}

fn json_string<T: Serialize>(value: &T) -> String {
    serde_json::to_string(value).unwrap_or_else(|e| format!("serialization error: {e}"))
}

fn case_parameters(input: &CaseInput) -> proto::CaseParameters {
    let c = &input.case.case;
    let mut p = proto::CaseParameters {
        name: c.name.clone(),
        index: input.case_index as u32,
        impact_speed_mps: c.impact_speed_mps,
        peakedness_n: c.peakedness_n,
        slope_sigma: c.slope_sigma,
        azimuth_deg: c.azimuth_rad.to_degrees(),
        random_azimuth: c.random_azimuth,
        member_count: input.case.ensemble.members.len() as u32,
        covered_probability: input.case.ensemble.covered_probability.unwrap_or(0.0),
        ..Default::default()
    };
    match c.sampling {
        Sampling::Quadrature { intervals, s_max } => {
            p.sampling = "quadrature".into();
            p.intervals = intervals;
            p.s_max = s_max;
        }
        Sampling::MonteCarlo { members, seed } => {
            p.sampling = "monte-carlo".into();
            p.monte_carlo_members = members;
            p.seed = seed;
        }
    }
    p
}

fn run_info(input: &CaseInput, tracks: &[Track]) -> proto::RunInfo {
    let pl = input.pipeline;
    let b = &pl.body;
    let (j1, j2) = input.dynamics.inertia();
    proto::RunInfo {
        timestamp: Some(pb_time(SIM_EPOCH_UNIX_NS)),
        pipeline_name: pl.name().to_string(),
        pipeline_sha256: pl.hash(),
        crate_version: env!("CARGO_PKG_VERSION").to_string(),
        seed: pl.seed,
        shard_index: input.shard.index,
        shard_count: input.shard.count,
        depths_m: pl.depths_m().to_vec(),
        case_parameters: Some(case_parameters(input)),
        body: Some(proto::BodyParameters {
            name: b.name.clone(),
            mass_kg: b.mass_kg,
            length_m: b.length_m,
            diameter_m: b.diameter_m,
            volume_m3: b.volume_m3,
            cm_cv_offset_m: b.cm_cv_offset_m,
            axial_inertia_kgm2: j1,
            transverse_inertia_kgm2: j2,
        }),
        decimation: pl.outputs.mcap.decimation,
        integrator_json: json_string(&pl.integrator),
        model_json: json_string(&pl.model),
        stopping_json: json_string(&pl.stopping),
        members: tracks
            .iter()
            .map(|t| {
                let m = t.member;
                proto::MemberInfo {
                    member: m.member.index,
                    frame_id: if t.samples.is_empty() {
                        String::new()
                    } else {
                        t.frame_id.clone()
                    },
                    slope_scaled: m.member.slope_scaled,
                    slope: m.member.slope,
                    inclination_deg: m.member.inclination_rad.to_degrees(),
                    azimuth_deg: m.member.azimuth_rad.to_degrees(),
                    weight: m.member.weight,
                    stop_reason: m.stop_reason.as_str().to_string(),
                    failed: m.stop_reason.is_quarantined(),
                    t_final_s: m.t_final_s,
                    steps_accepted: m.steps_accepted,
                    steps_rejected: m.steps_rejected,
                    samples: t.samples.len() as u64,
                    recorded: m.trajectory.is_some(),
                }
            })
            .collect(),
        epoch_unix_ns: SIM_EPOCH_UNIX_NS,
    }
}

fn metadata_records(input: &CaseInput, tracks: &[Track]) -> Vec<Metadata> {
    let pl = input.pipeline;
    let mcap_cfg = &pl.outputs.mcap;
    let mut run = BTreeMap::new();
    run.insert("run_id".into(), crate::run_id::run_id(pl));
    run.insert("pipeline".into(), pl.name().to_string());
    run.insert("description".into(), pl.description.clone());
    run.insert("pipeline_sha256".into(), pl.hash());
    run.insert("crate".into(), env!("CARGO_PKG_NAME").to_string());
    run.insert(
        "crate_version".into(),
        env!("CARGO_PKG_VERSION").to_string(),
    );
    run.insert("seed".into(), pl.seed.to_string());
    run.insert("shard_index".into(), input.shard.index.to_string());
    run.insert("shard_count".into(), input.shard.count.to_string());
    run.insert("depths_m".into(), json_string(&pl.depths_m));
    run.insert("epoch_unix_ns".into(), SIM_EPOCH_UNIX_NS.to_string());
    run.insert(
        "time_mapping".into(),
        "log_time_ns = epoch_unix_ns + round(t_s * 1e9); epoch = 2000-01-01T00:00:00Z".into(),
    );
    run.insert("decimation".into(), mcap_cfg.decimation.to_string());
    run.insert("members_selection".into(), json_string(&mcap_cfg.members));
    run.insert("compression".into(), json_string(&mcap_cfg.compression));

    let c = &input.case.case;
    let mut case = BTreeMap::new();
    case.insert("name".into(), c.name.clone());
    case.insert("index".into(), input.case_index.to_string());
    case.insert("impact_speed_mps".into(), json_string(&c.impact_speed_mps));
    case.insert("peakedness_n".into(), json_string(&c.peakedness_n));
    case.insert("slope_sigma".into(), json_string(&c.slope_sigma));
    if let Some(w) = &c.sea_state {
        case.insert("sea_state".into(), json_string(w));
    }
    case.insert("sampling".into(), json_string(&c.sampling));
    case.insert(
        "azimuth_deg".into(),
        json_string(&c.azimuth_rad.to_degrees()),
    );
    case.insert("random_azimuth".into(), c.random_azimuth.to_string());
    case.insert(
        "member_count".into(),
        input.case.ensemble.members.len().to_string(),
    );
    if let Some(p) = input.case.ensemble.covered_probability {
        case.insert("covered_probability".into(), json_string(&p));
    }
    let recorded: Vec<u32> = tracks
        .iter()
        .filter(|t| !t.samples.is_empty())
        .map(|t| t.member.member.index)
        .collect();
    case.insert("recorded_members".into(), json_string(&recorded));
    let failed: Vec<(u32, &str)> = tracks
        .iter()
        .filter(|t| t.member.stop_reason.is_quarantined())
        .map(|t| (t.member.member.index, t.member.stop_reason.as_str()))
        .collect();
    case.insert("quarantined_members".into(), json_string(&failed));

    vec![
        Metadata {
            name: "run".into(),
            metadata: run,
        },
        Metadata {
            name: "case".into(),
            metadata: case,
        },
        Metadata {
            name: "body".into(),
            metadata: json_fields(&pl.body),
        },
        Metadata {
            name: "model".into(),
            metadata: json_fields(&pl.model),
        },
        Metadata {
            name: "integrator".into(),
            metadata: json_fields(&pl.integrator),
        },
        Metadata {
            name: "stopping".into(),
            metadata: json_fields(&pl.stopping),
        },
        Metadata {
            name: "outputs.mcap".into(),
            metadata: json_fields(mcap_cfg),
        },
    ]
}

fn fg_schema(schema: Option<foxglove::Schema>) -> foxglove::Schema {
    schema.expect("foxglove well-known types always carry a schema")
}

/// The Header's library string: who wrote the file (our writer, with the `mcap` crate's records),
/// for anyone debugging a file with `mcap info`.
pub fn writer_library() -> String {
    format!(
        "wavestrike/{} (records: {})",
        env!("CARGO_PKG_VERSION"),
        ::mcap::LIBRARY_IDENTIFIER
    )
}

/// Write one case's MCAP file to `w` (`path` names it in errors). Returns the writer, finished
/// (summary written), and the number of messages.
pub fn write_case<W: Write>(w: W, path: &Path, input: &CaseInput) -> Result<(W, u64), SinkError> {
    let pl = input.pipeline;
    let cfg = &pl.outputs.mcap;
    // zstd at `outputs.mcap.zstd_level` (see docs/mcap.md for the choice of the default); lz4
    // at its fast default level.
    let compression = match cfg.compression {
        McapCompression::Zstd => ChunkCompression::Zstd {
            level: cfg.zstd_level,
        },
        McapCompression::Lz4 => ChunkCompression::Lz4,
        McapCompression::None => ChunkCompression::None,
    };
    let writer = McapWriteOptions::new()
        .compression(compression)
        .chunk_size(cfg.chunk_size_bytes)
        .library(writer_library())
        .create(w, path)?;
    let mut out = Out {
        writer,
        seq: Vec::new(),
    };

    let case_name = input.case.case.name.as_str();
    let mut tracks: Vec<Track> = input.case.members.iter().map(Track::new).collect();

    // Metadata and the attachment first: written later they would close the open chunk.
    for m in metadata_records(input, &tracks) {
        out.writer.write_metadata(&m)?;
    }
    out.writer.attach(&Attachment {
        log_time: SIM_EPOCH_UNIX_NS,
        create_time: SIM_EPOCH_UNIX_NS,
        name: crate::layout::PIPELINE_FILE.to_string(),
        media_type: "application/toml".into(),
        data: std::borrow::Cow::Borrowed(pl.source_toml.as_bytes()),
    })?;

    let fds = proto::FILE_DESCRIPTOR_SET;
    let w = &mut out.writer;
    let s_run = w.add_schema(proto::RUN_INFO_SCHEMA, PROTOBUF, fds)?;
    let s_state = w.add_schema(proto::BODY_STATE_SCHEMA, PROTOBUF, fds)?;
    let s_cross = w.add_schema(proto::DEPTH_CROSSING_SCHEMA, PROTOBUF, fds)?;
    let mut fg_ids = Vec::new();
    for schema in [
        fg_schema(fg::FrameTransform::get_schema()),
        fg_schema(fg::SceneUpdate::get_schema()),
        fg_schema(fg::Log::get_schema()),
    ] {
        fg_ids.push(w.add_schema(&schema.name, &schema.encoding, &schema.data)?);
    }
    let none = BTreeMap::new();
    let ch = Channels {
        run: w.add_channel(s_run, "/run", PROTOBUF, &none)?,
        tf: w.add_channel(fg_ids[0], "/tf", PROTOBUF, &none)?,
        body_state: w.add_channel(s_state, "/body_state", PROTOBUF, &none)?,
        scene: w.add_channel(fg_ids[1], "/scene", PROTOBUF, &none)?,
        events: w.add_channel(fg_ids[2], "/events", PROTOBUF, &none)?,
        crossings: w.add_channel(s_cross, "/crossings", PROTOBUF, &none)?,
    };

    let info = run_info(input, &tracks);
    out.put(ch.run, SIM_EPOCH_UNIX_NS, &info)?;

    let geo = SceneGeometry::of_pipeline(pl);
    let water = pl.model.water_velocity_mps;
    let depths = pl.depths_m();
    let log_name = format!("wavestrike/{case_name}");

    // k-way merge of the members' timelines: (time, member position, item index).
    let mut heap: BinaryHeap<Reverse<(u64, usize)>> = tracks
        .iter()
        .enumerate()
        .filter(|(_, t)| !t.items.is_empty())
        .map(|(p, t)| Reverse((t.items[0].ns, p)))
        .collect();
    while let Some(Reverse((ns, p))) = heap.pop() {
        let track = &mut tracks[p];
        let item = track.items[track.next];
        track.next += 1;
        if let Some(next) = track.items.get(track.next) {
            heap.push(Reverse((next.ns, p)));
        }
        debug_assert_eq!(item.ns, ns);
        match item.kind {
            ItemKind::Sample(i) => {
                let i = i as usize;
                let (t, y) = track.samples[i];
                let q = orientation(&y);
                track.tf.timestamp = Some(fg_time(ns));
                track.tf.translation = Some(fg::Vector3 {
                    x: y[0],
                    y: y[1],
                    z: y[2],
                });
                track.tf.rotation = fg_quat(&q);
                out.put(ch.tf, ns, &track.tf)?;
                fill_state(&mut track.state, &track.diagnostics[i], t, &y, ns);
                out.put(ch.body_state, ns, &track.state)?;
                if track.is_scene_sample(i) {
                    let scene = scene_update(&geo, track, i, ns);
                    out.put(ch.scene, ns, &scene)?;
                }
            }
            ItemKind::Crossing(d) => {
                let d = d as usize;
                let c = track.member.crossings[d]
                    .as_ref()
                    .expect("crossing items are made from present crossings");
                let s = c.summary(water);
                let m = &track.member.member;
                let msg = proto::DepthCrossing {
                    timestamp: Some(pb_time(ns)),
                    case_name: case_name.to_string(),
                    case_index: input.case_index as u32,
                    member: m.index,
                    frame_id: track.frame_id.clone(),
                    depth_m: depths[d],
                    depth_index: d as u32,
                    t_s: s.t_s,
                    x_m: s.x_m,
                    y_m: s.y_m,
                    z_m: s.z_m,
                    r_m: s.r_m,
                    vx_mps: s.vx_mps,
                    vy_mps: s.vy_mps,
                    vz_mps: s.vz_mps,
                    speed_mps: s.speed_mps,
                    attack_angle_deg: s.attack_angle_deg,
                    qw: s.qw,
                    qx: s.qx,
                    qy: s.qy,
                    qz: s.qz,
                    pitch_down_deg: s.pitch_down_deg,
                    axis_azimuth_deg: s.axis_azimuth_deg,
                    wx_radps: s.wx_radps,
                    wy_radps: s.wy_radps,
                    wz_radps: s.wz_radps,
                    slope_scaled: m.slope_scaled,
                    inclination_deg: m.inclination_rad.to_degrees(),
                    azimuth_deg: m.azimuth_rad.to_degrees(),
                    weight: m.weight,
                };
                out.put(ch.crossings, ns, &msg)?;
                let log = fg::Log {
                    timestamp: Some(fg_time(ns)),
                    level: fg::log::Level::Info as i32,
                    message: format!(
                        "member {} crossed H = {} m at t = {:.6} s: r = {:.4} m, speed = {:.2} m/s, attack angle = {:.3} deg",
                        m.index, depths[d], s.t_s, s.r_m, s.speed_mps, s.attack_angle_deg
                    ),
                    name: log_name.clone(),
                    file: String::new(),
                    line: 0,
                };
                out.put(ch.events, ns, &log)?;
            }
            ItemKind::Stop => {
                let m = track.member;
                let reason = m.stop_reason;
                let (level, message) = if reason.is_failure() {
                    (
                        fg::log::Level::Error,
                        format!(
                            "member {} quarantined at t = {:.6} s: {} (numerical failure; excluded from the statistics)",
                            m.member.index, m.t_final_s, reason
                        ),
                    )
                } else if reason.is_quarantined() {
                    (
                        fg::log::Level::Warning,
                        format!(
                            "member {} quarantined at t = {:.6} s: {} (stopped before the deepest depth; excluded where not reached)",
                            m.member.index, m.t_final_s, reason
                        ),
                    )
                } else {
                    (
                        fg::log::Level::Info,
                        format!(
                            "member {} stopped at t = {:.6} s: {}",
                            m.member.index, m.t_final_s, reason
                        ),
                    )
                };
                let log = fg::Log {
                    timestamp: Some(fg_time(ns)),
                    level: level as i32,
                    message,
                    name: log_name.clone(),
                    file: String::new(),
                    line: 0,
                };
                out.put(ch.events, ns, &log)?;
            }
        }
    }

    let (w, stats) = out.writer.finish()?;
    Ok((w, stats.message_count))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::{run, RunOptions};
    use std::io::{self, Cursor, Seek, SeekFrom};

    fn smoke() -> (Pipeline, RunResult) {
        let p = Pipeline::from_path(
            &Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines/smoke.toml"),
        )
        .expect("smoke pipeline parses");
        let r = run(&p, &RunOptions::default()).expect("thread pool");
        (p, r)
    }

    /// The input of the run's first case.
    fn first_case<'a>(p: &'a Pipeline, r: &'a RunResult, dynamics: &'a Dynamics) -> CaseInput<'a> {
        CaseInput {
            pipeline: p,
            dynamics,
            shard: r.shard,
            case_index: 0,
            case: &r.cases[0],
        }
    }

    /// A seekable sink that fails once more than `budget` bytes were written.
    struct FailAfter {
        inner: Cursor<Vec<u8>>,
        budget: u64,
    }
    impl Write for FailAfter {
        fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
            if self.inner.position() + buf.len() as u64 > self.budget {
                return Err(io::Error::other("device full (test)"));
            }
            self.inner.write(buf)
        }
        fn flush(&mut self) -> io::Result<()> {
            Ok(())
        }
    }
    impl Seek for FailAfter {
        fn seek(&mut self, pos: SeekFrom) -> io::Result<u64> {
            self.inner.seek(pos)
        }
    }

    #[test]
    fn simulated_time_maps_onto_the_fixed_epoch() {
        assert_eq!(log_time_ns(0.0), 946_684_800_000_000_000);
        assert_eq!(log_time_ns(1.5), SIM_EPOCH_UNIX_NS + 1_500_000_000);
        assert_eq!(log_time_ns(-1.0), SIM_EPOCH_UNIX_NS);
        let t = fg_time(log_time_ns(2.25));
        assert_eq!((t.sec(), t.nsec()), (SIM_EPOCH_UNIX_S + 2, 250_000_000));
        let p = pb_time(log_time_ns(2.25));
        assert_eq!(
            (p.seconds, p.nanos),
            (SIM_EPOCH_UNIX_S as i64 + 2, 250_000_000)
        );
    }

    #[test]
    fn writer_errors_are_sink_errors_at_every_stage() {
        let (p, r) = smoke();
        let dynamics = Dynamics::new(&p.body, &p.model);
        let input = first_case(&p, &r, &dynamics);
        let path = Path::new("mcap/quadrature.test.mcap");
        let full = write_case(Cursor::new(Vec::new()), path, &input)
            .expect("an unlimited sink succeeds")
            .0
            .into_inner();
        assert!(full.len() > 10_000);
        // Fail in the header, in the metadata, inside the chunks, and in the summary.
        for budget in [4, 600, full.len() as u64 / 2, full.len() as u64 - 100] {
            let w = FailAfter {
                inner: Cursor::new(Vec::new()),
                budget,
            };
            match write_case(w, path, &input) {
                Err(SinkError::Io { path: p, source }) => {
                    assert_eq!(p, path, "budget {budget}");
                    assert!(source.to_string().contains("device full"), "{source}");
                }
                Err(other) => panic!("budget {budget}: unexpected error {other}"),
                Ok(_) => panic!("budget {budget}: a failing writer reported success"),
            }
        }
    }

    #[test]
    fn the_outputs_mcap_metadata_records_the_zstd_level_and_chunks_use_it() {
        let (mut p, r) = smoke();
        p.outputs.mcap.zstd_level = 3;
        let dynamics = Dynamics::new(&p.body, &p.model);
        let input = first_case(&p, &r, &dynamics);
        let path = Path::new("mcap/quadrature.test.mcap");
        let (bytes, messages) = write_case(Vec::new(), path, &input).unwrap();
        let summary = ::mcap::Summary::read(&bytes).unwrap().unwrap();
        assert_eq!(summary.stats.as_ref().unwrap().message_count, messages);
        assert!(summary
            .chunk_indexes
            .iter()
            .all(|c| c.compression == "zstd"));
        let outputs = summary
            .metadata_indexes
            .iter()
            .find(|m| m.name == "outputs.mcap")
            .expect("an outputs.mcap metadata record");
        let m = ::mcap::read::metadata(&bytes, outputs).unwrap();
        assert_eq!(m.metadata["zstd_level"], "3");
        assert_eq!(m.metadata["compression"], "zstd");
        let read = ::mcap::MessageStream::new(&bytes).unwrap().count() as u64;
        assert_eq!(read, messages);
    }

    #[test]
    fn an_uncreatable_directory_is_a_sink_error_and_leaves_no_file() {
        let (p, r) = smoke();
        let dir = tempfile::tempdir().unwrap();
        // `mcap` exists as a plain file, so the directory cannot be created.
        std::fs::write(dir.path().join(DIR), b"not a directory").unwrap();
        let e = write_run(dir.path(), &p, &r).expect_err("cannot create mcap/");
        assert!(matches!(e, SinkError::Io { .. }), "{e}");
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, vec![std::ffi::OsString::from(DIR)]);
    }

    #[test]
    fn a_failed_publish_leaves_neither_final_name_nor_temporary() {
        let (p, r) = smoke();
        let dir = tempfile::tempdir().unwrap();
        // The final name of the first case is taken by a non-empty directory: rename fails.
        let blocked = dir.path().join(case_file(&r.cases[0].case.name, r.shard));
        std::fs::create_dir_all(blocked.join("occupied")).unwrap();
        let e = write_run(dir.path(), &p, &r).expect_err("rename over a directory fails");
        assert!(matches!(e, SinkError::Io { .. }), "{e}");
        assert!(blocked.is_dir(), "the directory is untouched");
        for entry in std::fs::read_dir(dir.path().join(DIR)).unwrap() {
            let name = entry.unwrap().file_name().to_string_lossy().into_owned();
            assert!(!name.ends_with(".tmp"), "temporary {name} left behind");
        }
    }

    #[test]
    fn files_are_byte_identical_whatever_the_thread_count() {
        let p = Pipeline::from_path(
            &Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines/smoke.toml"),
        )
        .unwrap();
        let mut bytes = Vec::new();
        for threads in [1, 3] {
            let r = run(
                &p,
                &RunOptions {
                    threads: Some(threads),
                    ..Default::default()
                },
            )
            .unwrap();
            let dir = tempfile::tempdir().unwrap();
            let files = write_run(dir.path(), &p, &r).unwrap();
            assert_eq!(files.len(), p.cases.len());
            bytes.push(
                files
                    .iter()
                    .map(|f| std::fs::read(dir.path().join(&f.file)).unwrap())
                    .collect::<Vec<_>>(),
            );
        }
        assert!(
            bytes[0] == bytes[1],
            "MCAP bytes depend on the thread count"
        );
        // The Header names this crate as the writer: magic (8 bytes), opcode, u64 length,
        // profile (u32 length + bytes), then the library string.
        let file = &bytes[0][0];
        assert_eq!(file[8], ::mcap::records::op::HEADER);
        let profile_len = u32::from_le_bytes(file[17..21].try_into().unwrap()) as usize;
        let at = 21 + profile_len;
        let library_len = u32::from_le_bytes(file[at..at + 4].try_into().unwrap()) as usize;
        let library = std::str::from_utf8(&file[at + 4..at + 4 + library_len]).unwrap();
        assert_eq!(library, writer_library());
        assert!(library.starts_with("wavestrike/"), "{library}");
    }
}

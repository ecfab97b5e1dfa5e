//! A member's timeline: its samples, depth crossings and stop merged into one time-ordered list
//! of items, with the message templates the writer fills in place per sample (so the hot loop of
//! `write_case` allocates nothing).

use foxglove::messages as fg;

use super::{log_time_ns, member_frame, SIM_EPOCH_UNIX_NS, WAKE_UPDATES, WORLD_FRAME};
use crate::model::dynamics::Diagnostics;
use crate::model::state::State;
use crate::pipeline::MemberResult;
use crate::sinks::proto;
use crate::slicing::DepthCrossing;

/// One step of a member's timeline.
#[derive(Debug, Clone, Copy)]
pub(super) enum ItemKind {
    /// Sample i: transform, body state, and (every `wake_every`) a scene update.
    Sample(u32),
    /// Crossing of depth index d.
    Crossing(u16),
    /// End of the member: stop reason (and quarantine when it failed).
    Stop,
}

#[derive(Debug, Clone, Copy)]
pub(super) struct Item {
    pub(super) ns: u64,
    pub(super) kind: ItemKind,
}

/// A member's messages, prepared once (the templates are mutated in place per sample so the
/// hot loop allocates nothing).
pub(super) struct Track<'a> {
    pub(super) member: &'a MemberResult,
    /// The finite prefix of the recorded trajectory (a failed member may end in a non-finite state).
    pub(super) samples: &'a [(f64, State)],
    /// The diagnostics recorded with each of `samples`.
    pub(super) diagnostics: &'a [Diagnostics],
    pub(super) items: Vec<Item>,
    pub(super) next: usize,
    pub(super) wake_every: usize,
    /// `member_<k>`.
    pub(super) frame_id: String,
    pub(super) tf: fg::FrameTransform,
    pub(super) state: proto::BodyState,
}

impl<'a> Track<'a> {
    pub(super) fn new(member: &'a MemberResult) -> Track<'a> {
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

    pub(super) fn is_scene_sample(&self, i: usize) -> bool {
        i.is_multiple_of(self.wake_every) || i + 1 == self.samples.len()
    }
}

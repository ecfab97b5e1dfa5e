"""Reads every MCAP file of a wavestrike output directory with the Python `mcap` reader (CRCs
validated) and `mcap-protobuf-support`'s decoder (the decoding path Foxglove uses), and checks
what a Foxglove user relies on. Exits non-zero with a message on the first violation; on success
prints a JSON document (per-file counts and every /crossings message) for the Rust test to
compare with `wavestrike trajectory`.

usage: mcap_check.py OUT_DIR
"""

import glob
import json
import math
import os
import sys
from collections import defaultdict

from google.protobuf import descriptor_pb2
from mcap.reader import NonSeekingReader, make_reader
from mcap_protobuf.decoder import DecoderFactory

EXPECTED_TOPICS = {
    "/run": "wavestrike.v1.RunInfo",
    "/tf": "foxglove.FrameTransform",
    "/body_state": "wavestrike.v1.BodyState",
    "/scene": "foxglove.SceneUpdate",
    "/events": "foxglove.Log",
    "/crossings": "wavestrike.v1.DepthCrossing",
}
QUAT_TOL = 1e-9
# Simulated t = 0 (2000-01-01T00:00:00Z), the epoch of src/sinks/mcap/mod.rs.
EPOCH_NS = 946_684_800 * 1_000_000_000


def fail(msg):
    raise AssertionError(msg)


def ts_ns(ts):
    # google.protobuf.Timestamp (seconds, nanos) and foxglove.Timestamp (sec, nsec) share tags.
    if hasattr(ts, "seconds"):
        return ts.seconds * 1_000_000_000 + ts.nanos
    return ts.sec * 1_000_000_000 + ts.nsec


def check_unit(q, what):
    n = math.sqrt(q[0] ** 2 + q[1] ** 2 + q[2] ** 2 + q[3] ** 2)
    if abs(n - 1.0) > QUAT_TOL:
        fail(f"{what}: quaternion norm {n!r} is not 1")


def check_schema(schema):
    if schema.encoding != "protobuf":
        fail(f"schema {schema.name}: encoding {schema.encoding!r}, expected protobuf")
    fds = descriptor_pb2.FileDescriptorSet()
    fds.ParseFromString(schema.data)
    if fds.SerializeToString() != schema.data and len(fds.file) == 0:
        fail(f"schema {schema.name}: data is not a FileDescriptorSet")
    names = [f.name for f in fds.file]
    if len(names) != len(set(names)):
        fail(f"schema {schema.name}: duplicate file names {names}")
    messages = set()
    for f in fds.file:
        for m in f.message_type:
            messages.add(f"{f.package}.{m.name}" if f.package else m.name)
    if schema.name not in messages:
        fail(f"schema {schema.name}: not a message of its FileDescriptorSet ({sorted(messages)})")
    # Every import of every file is in the set (a set "with imports").
    for f in fds.file:
        for dep in f.dependency:
            if dep not in names:
                fail(f"schema {schema.name}: {f.name} imports {dep}, missing from the set")


def check_file(path, out_dir, summary_json):
    with open(path, "rb") as f:
        # Data-section and chunk CRCs, reading every record in file order.
        for _ in NonSeekingReader(f, validate_crcs=True).iter_messages():
            pass
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        if summary is None:
            fail(f"{path}: no summary section")
        if summary.statistics is None:
            fail(f"{path}: summary without statistics")
        if not summary.chunk_indexes:
            fail(f"{path}: no chunk indexes")
        for ci in summary.chunk_indexes:
            if ci.compression not in ("zstd", "lz4", ""):
                fail(f"{path}: chunk compression {ci.compression!r}")
            if not ci.message_index_offsets:
                fail(f"{path}: chunk at {ci.chunk_start_offset} without message indexes")
        for schema in summary.schemas.values():
            check_schema(schema)
        topics = {}
        for ch in summary.channels.values():
            if ch.message_encoding != "protobuf":
                fail(f"{path}: channel {ch.topic} encoding {ch.message_encoding!r}")
            schema = summary.schemas[ch.schema_id]
            if ch.topic in topics:
                fail(f"{path}: topic {ch.topic} on two channels")
            topics[ch.topic] = schema.name
        if topics != EXPECTED_TOPICS:
            fail(f"{path}: topics {topics}, expected {EXPECTED_TOPICS}")

        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        for name in ("run", "case", "body", "model", "integrator", "stopping"):
            if name not in meta:
                fail(f"{path}: metadata record {name!r} missing ({sorted(meta)})")
        if not meta["run"].get("crate_version") or len(meta["run"].get("pipeline_sha256", "")) != 64:
            fail(f"{path}: run metadata lacks crate_version / pipeline_sha256: {meta['run']}")
        attachments = list(reader.iter_attachments())
        toml = [a for a in attachments if a.name == "pipeline.toml"]
        if len(toml) != 1:
            fail(f"{path}: expected one pipeline.toml attachment, found {[a.name for a in attachments]}")
        with open(os.path.join(out_dir, "pipeline.toml"), "rb") as p:
            if toml[0].data != p.read():
                fail(f"{path}: attached pipeline.toml differs from the run's")

        counts = defaultdict(int)
        last_log = {}
        uses = []  # (log_time, frame_id, what)
        transforms = defaultdict(list)  # child -> [(log_time, parent)]
        run_infos = []
        states_per_member = defaultdict(int)
        crossings = []
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=True):
            cid = channel.id
            counts[cid] += 1
            lt = message.log_time
            if cid in last_log and lt < last_log[cid]:
                fail(f"{path}: {channel.topic} log time decreases ({last_log[cid]} -> {lt})")
            last_log[cid] = lt
            if message.publish_time != lt:
                fail(f"{path}: {channel.topic} publish time {message.publish_time} != log time {lt}")
            topic = channel.topic
            if topic == "/scene":
                if not decoded.entities:
                    fail(f"{path}: empty scene update")
                for e in decoded.entities:
                    if ts_ns(e.timestamp) != lt:
                        fail(f"{path}: scene entity {e.id} timestamp {ts_ns(e.timestamp)} != log time {lt}")
                    uses.append((lt, e.frame_id, f"/scene {e.id}"))
                    prims = list(e.cubes) + list(e.cylinders) + list(e.texts) + list(e.lines)
                    for p in prims:
                        o = p.pose.orientation
                        check_unit((o.w, o.x, o.y, o.z), f"{path}: /scene {e.id} primitive")
                continue
            if not decoded.HasField("timestamp"):
                fail(f"{path}: {topic} message without timestamp")
            if ts_ns(decoded.timestamp) != lt:
                fail(f"{path}: {topic} timestamp {ts_ns(decoded.timestamp)} != log time {lt}")
            if topic == "/tf":
                r = decoded.rotation
                check_unit((r.w, r.x, r.y, r.z), f"{path}: /tf {decoded.child_frame_id}")
                transforms[decoded.child_frame_id].append((lt, decoded.parent_frame_id))
            elif topic == "/body_state":
                check_unit((decoded.qw, decoded.qx, decoded.qy, decoded.qz), f"{path}: /body_state")
                # The body state's frame is member_<member> (see body_state.proto).
                uses.append((lt, f"member_{decoded.member}", "/body_state"))
                states_per_member[decoded.member] += 1
                # Derived fields are float32: they agree with the double state to float precision.
                depth, r = -decoded.z_m, math.hypot(decoded.x_m, decoded.y_m)
                if abs(decoded.depth_m - depth) > 1e-6 * max(1.0, abs(depth)) or abs(decoded.r_m - r) > 1e-6 * max(1.0, r):
                    fail(f"{path}: /body_state depth_m or r_m inconsistent with the position")
                if abs(round(decoded.t_s * 1e9) + EPOCH_NS - lt) > 1:
                    fail(f"{path}: /body_state t_s {decoded.t_s} does not map onto its log time {lt}")
            elif topic == "/crossings":
                check_unit((decoded.qw, decoded.qx, decoded.qy, decoded.qz), f"{path}: /crossings")
                uses.append((lt, decoded.frame_id, "/crossings"))
                crossings.append(
                    {
                        "case": decoded.case_name,
                        "member": decoded.member,
                        "depth_m": decoded.depth_m,
                        "depth_index": decoded.depth_index,
                        "t_s": decoded.t_s,
                        "r_m": decoded.r_m,
                        "slope_scaled": decoded.slope_scaled,
                        "azimuth_deg": decoded.azimuth_deg,
                    }
                )
            elif topic == "/run":
                run_infos.append(decoded)

        stats = summary.statistics
        if dict(counts) != {k: v for k, v in stats.channel_message_counts.items() if v}:
            fail(f"{path}: message counts {dict(counts)} != summary statistics {stats.channel_message_counts}")
        if sum(counts.values()) != stats.message_count:
            fail(f"{path}: {sum(counts.values())} messages read, statistics say {stats.message_count}")

        # Every frame used is reachable from world through transforms published no later.
        def reachable(frame, t, depth=0):
            if frame == "world":
                return True
            if depth > 32:
                return False
            return any(lt <= t and reachable(parent, t, depth + 1) for lt, parent in transforms.get(frame, []))

        earliest = {c: min(lt for lt, _ in v) for c, v in transforms.items()}
        for t, frame, what in uses:
            if frame == "world":
                continue
            if frame not in earliest or earliest[frame] > t:
                fail(f"{path}: {what} at {t} uses frame {frame!r} before any transform of it")
            if not reachable(frame, t):
                fail(f"{path}: {what} at {t}: frame {frame!r} not reachable from world")

        if len(run_infos) != 1:
            fail(f"{path}: {len(run_infos)} /run messages, expected 1")
        info = run_infos[0]
        recorded = {m.member: m.samples for m in info.members if m.recorded and m.samples}
        if dict(states_per_member) != recorded:
            fail(f"{path}: /body_state samples per member {dict(states_per_member)} != RunInfo {recorded}")

        # The crossings agree with the run's per-depth values in summary.json.
        case = info.case_parameters.name
        by_name = {c["name"]: c for c in summary_json["cases"]}
        if case in by_name and len(recorded) == by_name[case]["members"]:
            for d, depth in enumerate(by_name[case]["depths"]):
                rs = [c["r_m"] for c in crossings if c["depth_index"] == d]
                if len(rs) != depth["reached"]:
                    fail(f"{path}: {len(rs)} crossings of {depth['depth_m']} m, summary.json says {depth['reached']} reached")
                if any(c["depth_m"] != depth["depth_m"] for c in crossings if c["depth_index"] == d):
                    fail(f"{path}: crossing depth differs from summary.json's {depth['depth_m']}")
                if info.case_parameters.sampling == "monte-carlo" and rs:
                    mean = sum(rs) / len(rs)
                    if abs(mean - depth["mean_m"]) > 1e-9 * max(1.0, abs(depth["mean_m"])):
                        fail(f"{path}: mean crossing r at {depth['depth_m']} m = {mean}, summary.json mean_m = {depth['mean_m']}")
        return {
            "file": os.path.relpath(path, out_dir),
            "case": case,
            "impact_speed_mps": info.case_parameters.impact_speed_mps,
            "slope_sigma": info.case_parameters.slope_sigma,
            "messages": sum(counts.values()),
            "messages_per_topic": {summary.channels[c].topic: n for c, n in sorted(counts.items())},
            "members": len(recorded),
            "samples_per_member": {str(k): v for k, v in sorted(recorded.items())},
            "crossings": crossings,
        }


def main():
    out_dir = sys.argv[1]
    paths = sorted(glob.glob(os.path.join(out_dir, "mcap", "*.mcap")))
    if not paths:
        fail(f"no MCAP files in {out_dir}/mcap")
    with open(os.path.join(out_dir, "summary.json")) as f:
        summary_json = json.load(f)
    report = [check_file(p, out_dir, summary_json) for p in paths]
    json.dump({"files": report}, sys.stdout)


if __name__ == "__main__":
    main()

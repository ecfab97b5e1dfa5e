"""Reads the Parquet datasets of a wavestrike run with real clients and checks them.

usage: parquet_check.py OUT

1. pandas (read_parquet of the dataset directory), Polars (scan_parquet over the directory glob),
   pyarrow (dataset) and DuckDB (read_parquet over the glob) load drift/, members/ and stats/ and
   agree on row counts, column names and dtypes, which also match the files' Arrow schema.
2. The statistics are recomputed from drift/ alone, independently of the Rust code: quadrature
   cases with the paper's method (eqs 15-17: P_i from the slope CDF on the grid s_i = s_max i/I,
   a P_i-weighted mixture of uniforms over the slope intervals, normalised by the included P_i),
   Monte Carlo cases with numpy's (type-7) sample quantiles; both must equal stats/ and
   summary.json to 1e-9.
Prints one line per check; exits non-zero (AssertionError) on the first disagreement.
"""

import json
import math
import sys
import tomllib
from pathlib import Path

import duckdb
import numpy as np
import pandas as pd
import polars as pl
import pyarrow as pa
import pyarrow.dataset as ds
import pyarrow.parquet as pq

TOL = 1e-9
DATASETS = ("drift", "members", "stats")


def close(a, b, what):
    if a is None or b is None or (isinstance(a, float) and math.isnan(a)) or (
        isinstance(b, float) and math.isnan(b)
    ):
        a_none = a is None or (isinstance(a, float) and math.isnan(a))
        b_none = b is None or (isinstance(b, float) and math.isnan(b))
        assert a_none and b_none, f"{what}: {a!r} vs {b!r}"
        return
    assert abs(a - b) <= TOL * max(1.0, abs(b)), f"{what}: {a!r} vs {b!r} (diff {a - b:.3e})"


# --- canonical dtype names per client --------------------------------------------------------


def arrow_kind(t):
    if pa.types.is_dictionary(t):
        assert pa.types.is_string(t.value_type) or pa.types.is_large_string(t.value_type), t
        return "string"
    if pa.types.is_string(t) or pa.types.is_large_string(t):
        return "string"
    return {"double": "float64", "int32": "int32", "int64": "int64", "bool": "bool"}[str(t)]


def pandas_kind(dt):
    if isinstance(dt, pd.CategoricalDtype):
        return "string"
    s = str(dt)
    if s in ("str", "string", "object"):
        return "string"
    return {"float64": "float64", "int32": "int32", "int64": "int64", "bool": "bool"}[s]


def polars_kind(dt):
    if dt in (pl.Categorical, pl.String) or isinstance(dt, (pl.Categorical, pl.Enum)):
        return "string"
    return {pl.Float64: "float64", pl.Int32: "int32", pl.Int64: "int64", pl.Boolean: "bool"}[dt]


def duckdb_kind(t):
    return {
        "VARCHAR": "string",
        "DOUBLE": "float64",
        "INTEGER": "int32",
        "BIGINT": "int64",
        "BOOLEAN": "bool",
    }[str(t)]


def load_all(out: Path, name: str):
    """(rows, [(column, kind)]) per client, for one dataset."""
    d = out / name
    glob = f"{d}/*/*.parquet"
    got = {}

    df = pd.read_parquet(d)
    got["pandas"] = (len(df), [(c, pandas_kind(df[c].dtype)) for c in df.columns])

    lf = pl.scan_parquet(glob, hive_partitioning=True)
    schema = lf.collect_schema()
    rows = lf.select(pl.len()).collect().item()
    got["polars"] = (rows, [(c, polars_kind(t)) for c, t in schema.items()])

    table = ds.dataset(d, format="parquet", partitioning="hive").to_table()
    got["pyarrow"] = (table.num_rows, [(f.name, arrow_kind(f.type)) for f in table.schema])

    con = duckdb.connect()
    rel = con.sql(f"SELECT * FROM read_parquet('{glob}', hive_partitioning = true)")
    n = con.sql(f"SELECT count(*) FROM read_parquet('{glob}', hive_partitioning = true)").fetchall()[0][0]
    got["duckdb"] = (n, [(c, duckdb_kind(t)) for c, t in zip(rel.columns, rel.types)])
    con.close()
    return got


def check_clients(out: Path, summary):
    depths = len(summary["cases"][0]["depths"])
    members = sum(c["members"] for c in summary["cases"])
    expected_rows = {
        "drift": members * depths,
        "members": members,
        "stats": len(summary["cases"]) * depths,
    }
    for name in DATASETS:
        files = sorted((out / name).glob("*/*.parquet"))
        assert files, f"no files under {name}/"
        # The files' own schema (every shard must have the same one), plus the Hive key.
        schemas = {str(pq.read_schema(f).remove_metadata()) for f in files}
        assert len(schemas) == 1, f"{name}: shards disagree on the schema"
        file_schema = pq.read_schema(files[0])
        assert "shard" not in file_schema.names, f"{name}: partition key stored as a column"
        expected = [(f.name, arrow_kind(f.type)) for f in file_schema] + [("shard", "string")]
        for f in file_schema:
            assert f.metadata and f.metadata.get(b"doc"), f"{name}.{f.name}: no doc in field metadata"
        md = pq.read_metadata(files[0])
        kv = md.metadata
        for key in (
            b"wavestrike.pipeline_toml",
            b"wavestrike.pipeline_sha256",
            b"wavestrike.seed",
            b"wavestrike.model_switches",
            b"wavestrike.crate_version",
        ):
            assert key in kv, f"{name}: metadata key {key} missing"
        assert kv[b"wavestrike.pipeline_sha256"].decode() == summary["pipeline_sha256"]
        assert int(kv[b"wavestrike.seed"]) == summary["seed"]
        json.loads(kv[b"wavestrike.model_switches"])
        for rg in range(md.num_row_groups):
            for c in range(md.num_columns):
                assert md.row_group(rg).column(c).compression == "ZSTD"
        got = load_all(out, name)
        for client, (rows, cols) in got.items():
            assert rows == expected_rows[name], f"{name}/{client}: {rows} rows, expected {expected_rows[name]}"
            assert cols == expected, f"{name}/{client}: columns/dtypes\n{cols}\nexpected\n{expected}"
        print(f"{name}: {expected_rows[name]} rows, {len(expected)} columns; pandas, polars, pyarrow, duckdb agree")

    # Nulls for unreached depths, seen the same by Polars and DuckDB.
    glob = f"{out}/drift/*/*.parquet"
    d = pl.scan_parquet(glob, hive_partitioning=True).collect()
    unreached = d.filter(~pl.col("reached")).height
    for c in ("t_s", "x_m", "r_m", "r_over_h", "speed_mps", "qw", "wz_radps"):
        assert d[c].null_count() == unreached, f"drift.{c}: {d[c].null_count()} nulls, {unreached} unreached"
    n_duck = duckdb.sql(f"SELECT count(*) FROM read_parquet('{glob}') WHERE r_m IS NULL").fetchall()[0][0]
    assert n_duck == unreached
    print(f"drift: {unreached} unreached rows, null in every crossing column (polars, duckdb)")
    return unreached


# --- the statistics, recomputed --------------------------------------------------------------


def slope_cdf(s, n):
    """F(s) = 1 - (1 + s^2/(n-1))^(-n/2) (eq 12)."""
    return 1.0 - (1.0 + s * s / (n - 1.0)) ** (-n / 2.0)


def mixture_stats(r, reached, p, radius):
    """The paper's r-PDF: interval i (members i, i+1) spreads P_i uniformly between the two
    drifts; intervals with an unreached end are excluded; normalised by the included P_i."""
    comps = []
    excluded = 0.0
    for i, w in enumerate(p):
        if reached[i] and reached[i + 1]:
            comps.append((min(r[i], r[i + 1]), max(r[i], r[i + 1]), w))
        else:
            excluded += w
    out = {"excluded_probability": excluded, "reached": int(sum(reached))}
    total = sum(w for _, _, w in comps)
    if not comps or total <= 0:
        return out | {k: None for k in ("q05_m", "q50_m", "q95_m", "mean_m", "std_m", "skewness", "p_within_clearance")}

    def cdf(x, left=False):
        c = 0.0
        for a, b, w in comps:
            if a == b:
                c += w if (x > a if left else x >= a) else 0.0
            else:
                c += w * min(1.0, max(0.0, (x - a) / (b - a)))
        return c / total

    bps = sorted({v for a, b, _ in comps for v in (a, b)})

    def quantile(q):
        prev = None
        for x in bps:
            c = cdf(x)
            if c >= q:
                if prev is None:
                    return x
                c_prev, c_left = cdf(prev), cdf(x, left=True)
                if c_left >= q and c_left > c_prev:
                    return prev + (q - c_prev) / (c_left - c_prev) * (x - prev)
                return x
            prev = x
        return None

    def raw_moment(k):
        m = 0.0
        for a, b, w in comps:
            if a == b:
                m += w * a**k
            else:
                m += w * (b ** (k + 1) - a ** (k + 1)) / ((k + 1) * (b - a))
        return m / total

    m1, m2, m3 = raw_moment(1), raw_moment(2), raw_moment(3)
    var = max(m2 - m1 * m1, 0.0)
    sd = math.sqrt(var)
    mu3 = m3 - 3 * m1 * m2 + 2 * m1**3
    return out | {
        "q05_m": quantile(0.05),
        "q50_m": quantile(0.5),
        "q95_m": quantile(0.95),
        "mean_m": m1,
        "std_m": sd,
        "skewness": mu3 / sd**3 if sd > 1e-12 else None,
        "p_within_clearance": cdf(radius),
    }


def sample_stats(r, reached, radius):
    x = np.array([v for v, ok in zip(r, reached) if ok])
    out = {"excluded_probability": 1.0 - len(x) / len(r), "reached": len(x)}
    if len(x) == 0:
        return out | {k: None for k in ("q05_m", "q50_m", "q95_m", "mean_m", "std_m", "skewness", "p_within_clearance")}
    q = np.quantile(x, [0.05, 0.5, 0.95])  # numpy default: Hyndman-Fan type 7
    mean = float(x.mean())
    sd = float(x.std())
    m3 = float(((x - mean) ** 3).mean())
    return out | {
        "q05_m": float(q[0]),
        "q50_m": float(q[1]),
        "q95_m": float(q[2]),
        "mean_m": mean,
        "std_m": sd,
        "skewness": m3 / sd**3 if sd > 0 else None,
        "p_within_clearance": float((x <= radius).sum()) / len(x),
    }


def check_statistics(out: Path, summary):
    pipeline = tomllib.loads((out / "pipeline.toml").read_text())
    assert pipeline.get("statistics", {}).get("renormalise", True), "check assumes renormalise = true"
    radius = summary["clearance_radius_m"]
    drift = pd.read_parquet(out / "drift")
    stats = pd.read_parquet(out / "stats")
    checked = 0
    for case in summary["cases"]:
        name = case["name"]
        rows = drift[drift["case"] == name].sort_values(["member", "depth_m"])
        per_member = rows[rows["depth_m"] == rows["depth_m"].iloc[0]]
        n_members = len(per_member)
        assert n_members == case["members"], f"{name}: {n_members} members in drift/"
        assert list(per_member["member"]) == list(range(n_members))
        if case["sampling"] == "quadrature":
            n = float(per_member["peakedness_n"].iloc[0])
            intervals = n_members - 1
            s_max = float(per_member["slope_scaled"].iloc[-1])
            grid = [s_max * i / intervals for i in range(intervals + 1)]
            for i, (s, s_data) in enumerate(zip(grid, per_member["slope_scaled"])):
                close(float(s_data), s, f"{name}: s_{i} on the grid s_max i/I")
            p = [slope_cdf(grid[i + 1], n) - slope_cdf(grid[i], n) for i in range(intervals)]
            for i, w in enumerate(per_member["weight"].iloc[:-1]):
                close(float(w), p[i], f"{name}: weight of member {i} = P_{i}")
            close(case["covered_probability"], slope_cdf(s_max, n), f"{name}: covered probability F(s_max)")
        for depth in case["depths"]:
            h = depth["depth_m"]
            at = rows[rows["depth_m"] == h].sort_values("member")
            r = [None if pd.isna(v) else float(v) for v in at["r_m"]]
            reached = [bool(v) for v in at["reached"]]
            assert all((v is not None) == ok for v, ok in zip(r, reached))
            if case["sampling"] == "quadrature":
                mine = mixture_stats(r, reached, p, radius)
            else:
                mine = sample_stats(r, reached, radius)
            srow = stats[(stats["case"] == name) & (stats["depth_m"] == h)]
            assert len(srow) == 1, f"stats/: {len(srow)} rows for {name} at {h} m"
            srow = srow.iloc[0]
            assert int(srow["reached"]) == depth["reached"] == mine["reached"], f"{name} {h} m: reached"
            assert int(srow["excluded"]) == depth["excluded"] == n_members - mine["reached"]
            for k in ("q05_m", "q50_m", "q95_m", "mean_m", "std_m", "skewness", "p_within_clearance", "excluded_probability"):
                s_val = None if pd.isna(srow[k]) else float(srow[k])
                close(s_val, depth[k], f"{name} {h} m {k}: stats/ vs summary.json")
                close(mine[k], depth[k], f"{name} {h} m {k}: recomputed vs summary.json")
                checked += 1
            ci = depth.get("quantile_ci_m")
            for j, q in enumerate(("q05", "q50", "q95")):
                lo, hi = (None, None) if ci is None else ci[j]
                close(None if pd.isna(srow[f"{q}_ci_low_m"]) else float(srow[f"{q}_ci_low_m"]), lo, f"{name} {h} m {q} ci low")
                close(None if pd.isna(srow[f"{q}_ci_high_m"]) else float(srow[f"{q}_ci_high_m"]), hi, f"{name} {h} m {q} ci high")
            if case["sampling"] == "monte-carlo" and mine["q05_m"] is not None and ci is not None:
                assert ci[1][0] <= mine["q50_m"] <= ci[1][1] or mine["reached"] < 3, f"{name} {h} m: median outside its interval"
    print(f"statistics: {checked} values recomputed from drift/ equal stats/ and summary.json to {TOL}")


def main():
    out = Path(sys.argv[1])
    summary = json.loads((out / "summary.json").read_text())
    unreached = check_clients(out, summary)
    check_statistics(out, summary)
    print(f"ok ({unreached} unreached)")


if __name__ == "__main__":
    main()

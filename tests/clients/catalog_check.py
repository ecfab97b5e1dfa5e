"""Rows per run of every night's drift/ under ROOT, read by four independent readers.

usage: catalog_check.py ROOT   prints JSON {reader: {run: rows}}
"""
import glob
import json
import sys

import duckdb
import pandas as pd
import polars as pl
import pyarrow.dataset as ds

root = sys.argv[1]
pattern = f"{root}/*/*/drift/*/*.parquet"
files = sorted(glob.glob(pattern))
assert files, f"no drift files under {root}"

out = {}
frames = [pd.read_parquet(f) for f in files]
assert all(str(f["run"].dtype) == "category" for f in frames), "run is dictionary-encoded"
p = pd.concat(frames, ignore_index=True)
out["pandas"] = {str(k): int(v) for k, v in p.groupby(p["run"].astype(str)).size().items()}

q = pl.scan_parquet(pattern).group_by(pl.col("run").cast(pl.String)).len().collect()
out["polars"] = {r["run"]: int(r["len"]) for r in q.iter_rows(named=True)}

t = ds.dataset(files, format="parquet").to_table(columns=["run"])
counts = {}
for chunk in t.column("run").chunks:
    for v in chunk.to_pylist():
        counts[v] = counts.get(v, 0) + 1
out["pyarrow"] = counts

rows = duckdb.sql(
    f"SELECT CAST(run AS VARCHAR) AS run, count(*) AS n FROM read_parquet('{pattern}') GROUP BY ALL"
).fetchall()
out["duckdb"] = {r: int(n) for r, n in rows}

print(json.dumps(out, sort_keys=True))

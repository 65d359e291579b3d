#!/usr/bin/env python3
"""The queries of docs/archive.md, runnable: DuckDB or polars over many
exported campaigns at once.

Usage: python3 docs/archive_queries.py duckdb|polars ARCHIVE_ROOT REPORTS_ROOT

ARCHIVE_ROOT holds one folder per campaign written by `wtdaq export parquet`
(e.g. archive/demo-a, archive/demo-b); REPORTS_ROOT one folder per campaign
written by `wtdaq reduce` (e.g. reports/demo-a/results.csv).
"""

import sys

N_PER_LBF = 4.4482216152605


def with_duckdb(archive, reports):
    import duckdb

    con = duckdb.connect()
    print("mean C_D per model, all campaigns")
    print(con.sql(f"""
        SELECT model, count(*) AS points, avg(cd) AS mean_cd, stddev(cd) AS sd_cd
        FROM read_csv('{reports}/*/results.csv', types = {{'cd': 'DOUBLE'}})
        GROUP BY model ORDER BY mean_cd
    """))
    print("runs")
    print(con.sql(f"""
        SELECT regexp_extract(filename, '{archive}/([^/]+)/', 1) AS campaign,
               run_id, kind, model, alpha_deg, beta_deg
        FROM read_parquet('{archive}/*/runs.parquet', filename = true)
        ORDER BY campaign, run_id
    """))
    print("wind-off zero drift of Fy per run")
    print(con.sql(f"""
        WITH lc AS (
          SELECT regexp_extract(filename, '{archive}/([^/]+)/', 1) AS campaign, run_id, t_s,
                 fy_n
          FROM read_parquet('{archive}/*/loadcell/*/*.parquet',
                            hive_partitioning = true, union_by_name = true, filename = true)
        ), ends AS (
          SELECT campaign, run_id, max(t_s) AS t_end FROM lc GROUP BY ALL
        )
        SELECT campaign, run_id,
               avg(fy_n) FILTER (WHERE t_s < 10)         AS zero_open_n,
               avg(fy_n) FILTER (WHERE t_s > t_end - 10) AS zero_close_n,
               zero_close_n - zero_open_n                AS drift_n
        FROM lc JOIN ends USING (campaign, run_id)
        GROUP BY ALL ORDER BY campaign, run_id
    """))


def with_polars(archive, reports):
    import glob

    import polars as pl

    print("mean C_D per model, all campaigns")
    print(
        pl.scan_csv(f"{reports}/*/results.csv", schema_overrides={"cd": pl.Float64})
        .group_by("model")
        .agg(pl.len().alias("points"), pl.col("cd").mean().alias("mean_cd"), pl.col("cd").std().alias("sd_cd"))
        .sort("mean_cd")
        .collect()
    )
    print("runs")
    print(
        pl.scan_parquet(f"{archive}/*/runs.parquet", include_file_paths="path")
        .select(
            pl.col("path").str.extract(f"{archive}/([^/]+)/", 1).alias("campaign"),
            "run_id", "kind", "model", "alpha_deg", "beta_deg",
        )
        .sort("campaign", "run_id")
        .collect()
    )
    print("wind-off zero drift of Fy per run")
    # Runs in lbf and in N have different column names: one scan per file,
    # each put in newtons, then concatenated.
    scans = []
    for path in sorted(glob.glob(f"{archive}/*/loadcell/run_id=*/*.parquet")):
        lf = pl.scan_parquet(path, hive_partitioning=True, include_file_paths="path")
        names = lf.collect_schema().names()
        fy = pl.col("fy_n") if "fy_n" in names else pl.col("fy_lbf") * N_PER_LBF
        scans.append(lf.select(
            pl.col("path").str.extract(f"{archive}/([^/]+)/", 1).alias("campaign"),
            pl.col("run_id").cast(pl.String), "t_s", fy.alias("fy_n"),
        ))
    lc = pl.concat(scans)
    t_end = pl.col("t_s").max().over("campaign", "run_id")
    print(
        lc.with_columns(t_end.alias("t_end"))
        .group_by("campaign", "run_id")
        .agg(
            pl.col("fy_n").filter(pl.col("t_s") < 10).mean().alias("zero_open_n"),
            pl.col("fy_n").filter(pl.col("t_s") > pl.col("t_end") - 10).mean().alias("zero_close_n"),
        )
        .with_columns((pl.col("zero_close_n") - pl.col("zero_open_n")).alias("drift_n"))
        .sort("campaign", "run_id")
        .collect()
    )


def main():
    if len(sys.argv) != 4 or sys.argv[1] not in ("duckdb", "polars"):
        sys.exit(__doc__)
    engine, archive, reports = sys.argv[1], sys.argv[2].rstrip("/"), sys.argv[3].rstrip("/")
    (with_duckdb if engine == "duckdb" else with_polars)(archive, reports)


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""The polars reduction of a wtdaq campaign, for the speed comparison.

The same method as benches/pandas_reduce.py (Shah 2019, section 3.1.8: steady
holds of q from a rolling mean, force and q means over each hold, the
wind-off zero interpolated linearly in time, the sting tare interpolated in
q, rotation into the tunnel frame, C = F/(qS)), written the way polars is
meant to be used: its multi-threaded CSV reader, only the columns the
reduction needs, and the per-sample work done once, as a 0.1 s group-by
(the same bins wtdaq uses), with window means from the bins.

It reads a campaign of CSV runs, or an archive written by
`wtdaq export parquet` (a folder holding runs.parquet), with the same code.

benches/reduce.rs runs it on the same files in the same run as wtdaq and
the pandas script, and compares the cd values it prints
("point RUN Q_PA CD RE_EFF").

Usage: python3 benches/polars_reduce.py CAMPAIGN_DIR
"""

import csv
import math
import resource
import sys
import tomllib
from pathlib import Path

import numpy as np
import polars as pl

N_PER_LBF = 4.4482216152605
NM_PER_LBFIN = 0.1129848290276167
PA_PER_PSF = 47.880258980335996
MIN_Q_PA = 1.2 * PA_PER_PSF  # NCSU tunnel minimum, 1.2 psf
TF = 1.2515  # NCSU turbulence factor
FT = ["fx", "fy", "fz", "tx", "ty", "tz"]
BIN_S = 0.1


def header(path):
    if path.suffix == ".parquet":
        return pl.read_parquet_schema(path).keys()
    # The csv module reads a quoted header; utf-8-sig drops a BOM.
    with open(path, encoding="utf-8-sig", newline="") as f:
        return next(csv.reader(f))


def si_columns(cols):
    """(column, scale to SI, SI name) for each F/T channel."""
    out = []
    for c in FT:
        for unit, k in (("_n", 1.0), ("_nm", 1.0), ("_lbf", N_PER_LBF), ("_lbfin", NM_PER_LBFIN)):
            if c + unit in cols:
                out.append((c + unit, k, c))
                break
    return out


def read(path, columns):
    if path.suffix == ".parquet":
        return pl.read_parquet(path, columns=columns)
    return pl.read_csv(path, columns=columns)


def load_run(lc_path, tn_path):
    lcols = si_columns(header(lc_path))
    lc = read(lc_path, ["t_s"] + [c for c, _, _ in lcols])
    # The per-sample pass: 0.1 s bins (count, sums), in polars' engine.
    lbins = (
        lc.lazy()
        .with_columns((pl.col("t_s") / BIN_S + 1e-9).floor().cast(pl.Int64).alias("bin"))
        .group_by("bin")
        .agg([pl.len().alias("n"), pl.col("t_s").sum().alias("st")] + [(pl.col(c) * k).sum().alias(s) for c, k, s in lcols])
        .sort("bin")
        .collect()
    )
    tcols = header(tn_path)
    q = "q_pa" if "q_pa" in tcols else "q_psf"
    temp = "t_c" if "t_c" in tcols else "t_f"
    want = ["t_s", q, temp, "rho_kgm3"] + (["v_ms"] if "v_ms" in tcols else [])
    tn = read(tn_path, want)
    tn = tn.with_columns(
        (pl.col(q) * (1.0 if q == "q_pa" else PA_PER_PSF)).alias("q_pa"),
        (pl.col(temp) if temp == "t_c" else (pl.col(temp) - 32.0) / 1.8).alias("t_c"),
    )
    if "v_ms" not in tn.columns:
        tn = tn.with_columns((2.0 * pl.col("q_pa") / pl.col("rho_kgm3")).sqrt().alias("v_ms"))
    return lbins, tn.select(["t_s", "q_pa", "t_c", "rho_kgm3", "v_ms"])


def find_holds(tn):
    """Steady holds: where the 1 s rolling mean of q hardly changes over 3 s."""
    t = tn["t_s"].to_numpy()
    rate = 1.0 / np.median(np.diff(t[:1000]))
    w = int(round(rate))
    qm = tn["q_pa"].rolling_mean(w, center=True, min_samples=1)
    h = int(1.5 * w)
    change = (qm.shift(-h) - qm.shift(h)).abs().fill_null(float("inf")).to_numpy()
    q = qm.to_numpy()
    steady = change < np.maximum(0.01 * q, 0.5)
    holds, zeros = [], []
    edges = np.flatnonzero(np.diff(np.concatenate([[0], steady.astype(int), [0]])))
    for a, b in zip(edges[::2], edges[1::2]):
        t0, t1 = t[a] + 2.0, t[b - 1] - 2.0  # settling margin
        if t1 - t0 < 10.0:
            continue
        if np.median(q[a:b]) < 5.0:
            zeros.append((t0, t1))
        else:
            holds.append((t0, t1))
    first = holds[0][0] if holds else t[-1]
    last = holds[-1][1] if holds else t[0]
    opening = [z for z in zeros if z[1] <= first]
    closing = [z for z in zeros if z[0] >= last]
    return holds, (opening[0] if opening else None), (closing[-1] if closing else None)


def bin_mean(lbins, t0, t1):
    """Mean F/T and time over the whole bins inside [t0, t1)."""
    a, b = math.ceil(t0 / BIN_S - 1e-9), math.floor(t1 / BIN_S + 1e-9)
    m = lbins.filter((pl.col("bin") >= a) & (pl.col("bin") < b))
    n = m["n"].sum()
    return np.array([m[c].sum() / n for c in FT]), m["st"].sum() / n


def tunnel_mean(tn, t0, t1):
    m = tn.filter((pl.col("t_s") >= t0) & (pl.col("t_s") < t1))
    return [m[c].mean() for c in ("q_pa", "t_c", "rho_kgm3", "v_ms")]


def reduce_run(lbins, tn):
    holds, z0, z1 = find_holds(tn)
    t_end = (lbins["bin"].max() + 1) * BIN_S
    zero0, tz0 = bin_mean(lbins, 0.0, z0[1]) if z0 else (np.zeros(6), 0.0)
    if z1:
        zero1, tz1 = bin_mean(lbins, z1[0], t_end + 1.0)
    else:
        zero1, tz1 = zero0, tz0 + 1.0
    points = []
    for t0, t1 in holds:
        f, tm = bin_mean(lbins, t0, t1)
        cond = tunnel_mean(tn, t0, t1)
        zero = zero0 + (zero1 - zero0) * (tm - tz0) / (tz1 - tz0)
        points.append((cond, f - zero))
    return points


def body_from_tunnel(a_deg, b_deg):
    a, b = math.radians(a_deg), math.radians(b_deg)
    rx = np.array([[1, 0, 0], [0, math.cos(a), math.sin(a)], [0, -math.sin(a), math.cos(a)]])
    rz = np.array([[math.cos(b), math.sin(b), 0], [-math.sin(b), math.cos(b), 0], [0, 0, 1]])
    return rz @ rx


def sutherland(t_k):
    return 1.458e-6 * t_k**1.5 / (t_k + 110.4)


def runs_of(campaign):
    """(meta, loadcell file, tunnel file) of every run, CSV folders or an archive."""
    if (campaign / "runs.parquet").is_file():
        table = pl.read_parquet(campaign / "runs.parquet", columns=["run_id", "run_toml"])
        for rid, text in sorted(table.iter_rows()):
            part = lambda s: campaign / s / f"run_id={rid}" / "part-0.parquet"  # noqa: E731
            yield tomllib.loads(text), part("loadcell"), part("tunnel")
        return
    for run_dir in sorted(p for p in campaign.iterdir() if (p / "run.toml").is_file()):
        yield tomllib.loads((run_dir / "run.toml").read_text()), run_dir / "loadcell.csv", run_dir / "tunnel.csv"


def main():
    campaign = Path(sys.argv[1])
    runs = {}
    for meta, lc_path, tn_path in runs_of(campaign):
        lbins, tn = load_run(lc_path, tn_path)
        runs[meta["run_id"]] = (meta, reduce_run(lbins, tn))
    tares = {}
    for rid, (meta, pts) in runs.items():
        if meta["kind"] == "tare":
            q = np.array([c[0] for c, _ in pts])
            f = np.array([fb for _, fb in pts])
            order = np.argsort(q)
            tares[rid] = (q[order], f[order])
    for rid, (meta, pts) in runs.items():
        if meta["kind"] != "model":
            continue
        d = meta["diameter_m"]
        area = meta.get("reference_area_m2", math.pi * d * d / 4.0)
        tare = tares.get(meta.get("tare_run"))
        c_ob = body_from_tunnel(meta.get("alpha_deg", 0.0), meta.get("beta_deg", 0.0)).T
        for (q, t_c, rho, v), fb in pts:
            if q < MIN_Q_PA:
                continue
            if tare is not None:
                fb = fb - np.array([np.interp(q, tare[0], tare[1][:, i]) for i in range(6)])
            fo = c_ob @ fb[:3]
            cx, cy, cz = fo / (q * area)
            re_eff = TF * rho * v * d / sutherland(t_c + 273.15)
            print(f"point {rid} {q:.4f} {cy:.6f} {re_eff:.1f} cx {cx:.5f} cz {cz:.5f}")
    rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(f"peak_rss {rss_mb:.0f} MB")


if __name__ == "__main__":
    main()

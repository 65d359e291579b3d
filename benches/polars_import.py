"""The peer of `cargo bench --bench import`: polars reads the pandas-style
table and writes the run's loadcell.csv (t_s, seq, fx_n … tz_nm, six and
seven decimals), as `wtdaq import csv` does, and syncs it to disk as
wtdaq's run writer does (the seconds that took are printed after the rows).

Usage: python3 benches/polars_import.py TABLE.csv OUT.csv
"""

import os
import sys
import time

import polars as pl


def main():
    src, out = sys.argv[1], sys.argv[2]
    df = pl.read_csv(src)
    names = ["fx_n", "fy_n", "fz_n", "tx_nm", "ty_nm", "tz_nm"]
    cols = df.columns
    run = df.select(
        [pl.col(cols[1]).alias("t_s"), pl.int_range(0, pl.len(), dtype=pl.UInt64).alias("seq")]
        + [pl.col(c).alias(n) for c, n in zip(cols[2:8], names)]
    )
    run.write_csv(out, float_precision=6)
    # On disk, as wtdaq's run writer leaves its files before it renames
    # them into the run: the same durability on both sides.
    t = time.perf_counter()
    fd = os.open(out, os.O_RDONLY)
    os.fsync(fd)
    os.close(fd)
    print(run.height)
    print(f"fsync_s {time.perf_counter() - t:.3f}")


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""The npTDMS peer of benches/tdms.rs: read every channel of FILE into numpy
(and with --csv OUT, write t_s and the six columns with pandas, as an import
would). Prints the time, peak RSS and each channel's sum (for the bench to
check against wtdaq's reading).

    pip install npTDMS numpy pandas
    python3 benches/tdms_nptdms.py FILE [--csv OUT]
"""
import resource
import sys
import time

import numpy as np
from nptdms import TdmsFile


def main():
    path = sys.argv[1]
    csv_out = sys.argv[3] if len(sys.argv) > 3 and sys.argv[2] == "--csv" else None
    t0 = time.perf_counter()
    f = TdmsFile.read(path)
    chans = f["Load cell"].channels()
    cols = [c[:] for c in chans]
    if csv_out:
        import pandas as pd
        dt = chans[0].properties["wf_increment"]
        df = pd.DataFrame({"t_s": np.arange(len(cols[0])) * dt})
        for c, v in zip(chans, cols):
            df[c.name.lower() + "_n"] = v
        df.to_csv(csv_out, index=False)
    secs = time.perf_counter() - t0
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"{secs:.2f} s, peak RSS {rss:.0f} MB")
    print("sums " + ",".join(repr(float(np.sum(v))) for v in cols))


if __name__ == "__main__":
    main()

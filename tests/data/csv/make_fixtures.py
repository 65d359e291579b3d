#!/usr/bin/env python3
"""Write the CSV fixtures of tests/data/csv/ (standard library only).

Each file is written the way the tool it stands for writes tables, so the
importer is tested on what users really bring:

- pandas_forces.csv      pandas `df.to_csv(path)`: an unnamed index column,
                         float repr, headers with units in brackets;
- matlab_forces.csv      MATLAB `writematrix(M, path)`: no header, %.15g numbers
                         with exponents; forces in lbf, torques in lbf·in;
- excel_semicolon.csv    Excel "CSV UTF-8" in a decimal-comma locale: a BOM,
                         CR LF, `;` between fields, quoted header cells;
- labview_spreadsheet.txt LabVIEW "Write To Spreadsheet File": tabs, %.6f, no header;
- daq_volts.tsv          gauge volts of a DAQ F/T set-up (tab-separated, header
                         `g0 (V)` …, no time column: 1 kHz);
- campaign/              a small campaign (a sting tare and a sphere, C_D = 0.47
                         built in, each a load-cell table at 50 Hz and a tunnel
                         table at 10 Hz) and its manifest runs.csv.

Run from the repository root: `python3 tests/data/csv/make_fixtures.py`.
The output is deterministic (seeded).
"""

import math
import os
import random

HERE = os.path.dirname(os.path.abspath(__file__))

P_PA = 101_325.0
R_AIR = 287.05287
N_PER_LBF = 4.4482216152605
NM_PER_LBFIN = N_PER_LBF * 0.0254


def short_forces(n, rate, seed):
    """n samples of six small steady loads with noise, N and N·m."""
    rng = random.Random(seed)
    base = [0.8, 3.2, -1.1, 0.12, -0.05, 0.02]
    rows = []
    for i in range(n):
        t = i / rate
        rows.append([t] + [b + 0.01 * rng.gauss(0, 1) for b in base])
    return rows


def write_pandas(path, rows):
    with open(path, "w", newline="") as f:
        f.write(",time,Fx (N),Fy (N),Fz (N),Tx (N·m),Ty (N·m),Tz (N·m)\n")
        for k, r in enumerate(rows):
            f.write(",".join([str(k)] + [repr(round(v, 12)) for v in r]) + "\n")


def write_matlab(path, rows):
    with open(path, "w", newline="") as f:
        for r in rows:
            t, fx, fy, fz, tx, ty, tz = r
            vals = [t, fx / N_PER_LBF, fy / N_PER_LBF, fz / N_PER_LBF,
                    tx / NM_PER_LBFIN, ty / NM_PER_LBFIN, tz / NM_PER_LBFIN]
            f.write(",".join("%.15g" % v for v in vals) + "\n")


def write_excel(path, n, rate, seed):
    rng = random.Random(seed)
    with open(path, "w", newline="", encoding="utf-8-sig") as f:
        f.write('"t_s";"q";"T";"rho"\r\n')
        for i in range(n):
            t = i / rate
            q = 250.0 * (1 + 0.002 * rng.gauss(0, 1))
            tc = 20.0 + 0.01 * i
            rho = P_PA / (R_AIR * (tc + 273.15))
            cells = ["%g" % t, "%.4f" % q, "%.3f" % tc, "%.6E" % rho]
            f.write(";".join(c.replace(".", ",") for c in cells) + "\r\n")


def write_labview(path, rows):
    with open(path, "w", newline="") as f:
        for r in rows:
            f.write("\t".join("%.6f" % v for v in r) + "\n")


def write_volts(path, n, seed):
    """Gauge volts: 0.5 s wind-off at the bias, then a load step."""
    rng = random.Random(seed)
    bias = [0.0123, -0.0211, 0.0354, 0.0042, -0.0087, 0.0166]
    load = [0.35, -0.22, 1.10, 0.05, -0.12, 0.08]
    with open(path, "w", newline="") as f:
        f.write("\t".join("g%d (V)" % g for g in range(6)) + "\n")
        for i in range(n):
            on = i >= n // 2
            f.write("\t".join("%.7f" % (bias[g] + (load[g] if on else 0.0) + 2e-4 * rng.gauss(0, 1))
                              for g in range(6)) + "\n")


def campaign_run(path_lc, path_tu, cd, d_m, seed, lc_hz=50.0, tu_hz=10.0):
    """A run: 12 s wind off, holds at 150, 300, 500 Pa (6 s ramps, 12 s holds), 12 s wind off."""
    rng = random.Random(seed)
    setpoints = [150.0, 300.0, 500.0]
    wind_off, ramp, hold = 12.0, 6.0, 12.0
    duration = wind_off + len(setpoints) * (ramp + hold) + ramp + wind_off
    area = math.pi * d_m * d_m / 4.0
    sting_cds = 6.0e-4
    q = 0.0
    dt = 1.0 / lc_hz
    every = int(round(lc_hz / tu_hz))
    with open(path_lc, "w", newline="") as lc, open(path_tu, "w", newline="") as tu:
        lc.write(",time,Fx (N),Fy (N),Fz (N),Tx (N·m),Ty (N·m),Tz (N·m)\n")
        tu.write("t_s,q_pa,T (°C),rho (kg/m^3)\n")
        for i in range(int(duration * lc_hz)):
            t = i * dt
            k = int((t - wind_off) // (ramp + hold)) if t >= wind_off else -1
            target = setpoints[k] if 0 <= k < len(setpoints) else 0.0
            q += (target - q) * dt / 1.2
            t_c = 20.0 + 0.8 * t / duration
            rho = P_PA / (R_AIR * (t_c + 273.15))
            drag = (cd * area + sting_cds) * q
            fy = drag + 0.005 * rng.gauss(0, 1)
            fx = 0.004 * q * area + 0.005 * rng.gauss(0, 1)
            fz = -0.03 * q * area + 0.005 * rng.gauss(0, 1)
            tx, ty, tz = -0.15 * fz, 0.0005 * rng.gauss(0, 1), 0.15 * fx
            lc.write(",".join([str(i), repr(round(t, 9))] + ["%.5f" % v for v in (fx, fy, fz, tx, ty, tz)]) + "\n")
            if i % every == 0:
                qm = q * (1 + 0.002 * rng.gauss(0, 1))
                tu.write("%s,%.4f,%.4f,%.6f\n" % (repr(round(t, 9)), qm, t_c, rho))


def main():
    rows = short_forces(50, 1000.0, 1)
    write_pandas(os.path.join(HERE, "pandas_forces.csv"), rows)
    write_matlab(os.path.join(HERE, "matlab_forces.csv"), rows)
    write_labview(os.path.join(HERE, "labview_spreadsheet.txt"), rows)
    write_excel(os.path.join(HERE, "excel_semicolon.csv"), 20, 100.0, 2)
    write_volts(os.path.join(HERE, "daq_volts.tsv"), 1000, 3)
    c = os.path.join(HERE, "campaign")
    os.makedirs(c, exist_ok=True)
    campaign_run(os.path.join(c, "sting_loadcell.csv"), os.path.join(c, "sting_tunnel.csv"), 0.0, 0.08, 11)
    campaign_run(os.path.join(c, "sphere_loadcell.csv"), os.path.join(c, "sphere_tunnel.csv"), 0.47, 0.08, 12)
    with open(os.path.join(c, "runs.csv"), "w", newline="") as f:
        f.write("file,run_id,stream,kind,model,diameter_m,alpha_deg,beta_deg,tare_run\n")
        f.write("sting_loadcell.csv,sting-a0,loadcell,tare,sting,,0,0,\n")
        f.write("sting_tunnel.csv,sting-a0,tunnel,,,,,,\n")
        f.write("sphere_loadcell.csv,sphere-a0,loadcell,model,sphere,0.08,0,0,sting-a0\n")
        f.write("sphere_tunnel.csv,sphere-a0,tunnel,,,,,,\n")


if __name__ == "__main__":
    main()

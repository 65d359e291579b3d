#!/usr/bin/env python3
"""Write the synthetic ATI calibration files of this folder.

The numbers are not those of any real sensor. They come from an idealised
three-beam six-axis load cell (see SOURCE.md):

  beams at phi_b = 90 + 120 b degrees, b = 0, 1, 2;
  gauge 2b (axial/bending) sees Fz, Tx, Ty; gauge 2b+1 (shear) sees Fx, Fy, Tz;
  Fx[2b+1] = A_F cos phi_b    Fy[2b+1] = A_F sin phi_b    Fz[2b]   = A_Z
  Tx[2b]   = A_T cos phi_b    Ty[2b]   = A_T sin phi_b    Tz[2b+1] = -A_TZ
  plus a deterministic cross-talk KAPPA * A_row * sin(7 i + 3 j + 1),
  printed to five decimals as ATI prints its `values`.

Version 1.0 (`Axis` + `BasicTransform`) and version 1.1 (the same plus
`UserAxis`, the product of the tool transform and `values / scale`) are
written with CR LF line endings. Run from the repository root:

  python3 tests/data/ati/make_synthetic_cal.py

With `--si-130-10` it writes no file and prints the rows of a second,
SI-130-10-like synthetic sensor that tests/calibration.rs embeds.
"""
import math
import os
import sys

A_F, A_Z, A_T, A_TZ = 38.0, 19.0, 38.5, 18.5
KAPPA = 0.015
SCALE = ["4.4", "4.4", "1.4", "85", "85", "82"]
MAX = ["65", "65", "200", "5", "5", "5"]
DZ = "0.0115"
AXES = ["Fx", "Fy", "Fz", "Tx", "Ty", "Tz"]


def values(a_f=A_F, a_z=A_Z, a_t=A_T, a_tz=A_TZ, kappa=KAPPA, crosstalk=lambda i, j: math.sin(7 * i + 3 * j + 1)):
    A_F, A_Z, A_T, A_TZ = a_f, a_z, a_t, a_tz
    amp = [A_F, A_F, A_Z, A_T, A_T, A_TZ]
    v = [[0.0] * 6 for _ in range(6)]
    for b in range(3):
        phi = math.radians(90.0 + 120.0 * b)
        v[0][2 * b + 1] = A_F * math.cos(phi)
        v[1][2 * b + 1] = A_F * math.sin(phi)
        v[2][2 * b] = A_Z
        v[3][2 * b] = A_T * math.cos(phi)
        v[4][2 * b] = A_T * math.sin(phi)
        v[5][2 * b + 1] = -A_TZ
    for i in range(6):
        for j in range(6):
            v[i][j] += kappa * amp[i] * crosstalk(i, j)
    # As printed: five decimals.
    return [[float("%.5f" % x) for x in row] for row in v]


def row_text(row):
    return " " + "".join("%9.5f " % x for x in row)


def user_axis(v, scale=SCALE, dz=DZ):
    """BasicTransform (a shift Dz, no rotation) times values / scale."""
    b = [[v[i][j] / float(scale[i]) for j in range(6)] for i in range(6)]
    dz = float(dz)
    u = [list(r) for r in b]
    for j in range(6):
        # T' = T - d x F with d = (0, 0, Dz): Tx' = Tx + Dz Fy, Ty' = Ty - Dz Fx.
        u[3][j] = b[3][j] + dz * b[1][j]
        u[4][j] = b[4][j] - dz * b[0][j]
    return u


def write(path, version):
    v = values()
    lines = [
        '<?xml version="1.0" encoding="utf-8"?>',
        "<!-- Synthetic calibration written for the wtdaq tests: the structure of an ATI DAQ  -->",
        "<!-- F/T .cal file, the numbers of an idealised three-beam load cell (SOURCE.md).   -->",
        "<!-- Not a real sensor.                                                             -->",
        '<FTSensor  Serial="SYN6505" BodyStyle="Gamma" Family="DAQ" NumGages="6" CalFileVersion="%s">' % version,
        '\t<Calibration  PartNumber="SI-65-5" CalDate="12/15/2026" ForceUnits="N" TorqueUnits="N-m" DistUnits="m"'
        ' OutputMode="Ground Referenced Differential" OutputRange="20" HWTempComp="True" GainMultiplier="1"'
        ' CableLossDetection="False" OutputBipolar="True">',
    ]
    for i in range(6):
        lines.append('\t\t<Axis Name="%s" values="%s" max="%s" scale="%s"/>' % (AXES[i], row_text(v[i]), MAX[i], SCALE[i]))
    lines.append('\t\t<BasicTransform Dx="0" Dy="0" Dz="%s" Rx="0" Ry="0" Rz="0"/>' % DZ)
    if version == "1.1":
        u = user_axis(v)
        for i in range(6):
            lines.append('\t\t<UserAxis Name="%s" values="%s" max="%s"/>' % (AXES[i], row_text(u[i]), MAX[i]))
    lines += ["\t</Calibration>", "</FTSensor>", ""]
    with open(path, "w", newline="") as f:
        f.write("\r\n".join(lines) + "\r\n")


# The second sensor, SI-130-10-like (serial SYN13010), whose 1.0 `Axis` rows
# and 1.1 `UserAxis` rows tests/calibration.rs embeds: the same three-beam
# cell with amplitudes of its own, another cross-talk, and a Dz shift.
SI130_AMP = (37.5, 18.6, 37.3, 18.6)
SI130_KAPPA = 0.02
SI130_SCALE = ["2.34", "2.34", "0.75", "44.8", "44.8", "43.1"]
SI130_MAX = ["130", "130", "400", "10", "10", "10"]
SI130_DZ = "0.012"


def si130_rows():
    """The `Axis` and `UserAxis` lines of the SI-130-10-like sensor."""
    v = values(*SI130_AMP, kappa=SI130_KAPPA, crosstalk=lambda i, j: math.sin(3 * i + 5 * j + 2))
    u = user_axis(v, SI130_SCALE, SI130_DZ)
    axis = ['    <Axis Name="%s" values="%s" max="%s" scale="%s"/>' % (AXES[i], row_text(v[i]), SI130_MAX[i], SI130_SCALE[i]) for i in range(6)]
    user = ['    <UserAxis Name="%s" values="%s" max="%s"/>' % (AXES[i], row_text(u[i]), SI130_MAX[i]) for i in range(6)]
    return axis, user


if "--si-130-10" in sys.argv:
    # Print the rows that tests/calibration.rs embeds, and write no file.
    axis, user = si130_rows()
    print("\n".join(axis + ['    <BasicTransform Dx="0" Dy="0" Dz="%s" Rx="0" Ry="0" Rz="0"/>' % SI130_DZ] + user))
    sys.exit(0)

here = os.path.dirname(os.path.abspath(__file__))
write(os.path.join(here, "synthetic-gamma-si-65-5.cal"), "1.0")
write(os.path.join(here, "synthetic-gamma-si-65-5-v1.1.cal"), "1.1")

"""The plain Python pipeline a scientist writes, timed on the same file as `magcomp fit`.

It reads the CSV with pandas, turns roll/pitch/yaw (degrees, aerospace Z-Y-X, body FRD to NED)
into rotation matrices with numpy, and solves the twelve-parameter least squares
H_o = A_sm C_bn H_n + H_p for A_sm and H_p with numpy.linalg.lstsq. Usage:

    python3 scripts/side_by_side.py FILE.csv N,E,D

Prints the wall time of each stage and of the whole, and the fitted A_sm and H_p.
"""

import sys
import time

t0 = time.perf_counter()
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

t_import = time.perf_counter()
path, reference = sys.argv[1], sys.argv[2]
h_ned = np.array([float(v) for v in reference.split(",")])

df = pd.read_csv(path)
t_read = time.perf_counter()

b = df[["mag_x_nt", "mag_y_nt", "mag_z_nt"]].to_numpy()
roll, pitch, yaw = (np.radians(df[c].to_numpy()) for c in ("roll_deg", "pitch_deg", "yaw_deg"))
cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
# C_nb (body -> NED) rows; the reference in the body frame is C_nb^T h_ned.
c_nb = np.empty((len(df), 3, 3))
c_nb[:, 0, 0] = cp * cy
c_nb[:, 0, 1] = sr * sp * cy - cr * sy
c_nb[:, 0, 2] = cr * sp * cy + sr * sy
c_nb[:, 1, 0] = cp * sy
c_nb[:, 1, 1] = sr * sp * sy + cr * cy
c_nb[:, 1, 2] = cr * sp * sy - sr * cy
c_nb[:, 2, 0] = -sp
c_nb[:, 2, 1] = sr * cp
c_nb[:, 2, 2] = cr * cp
h_body = np.einsum("nji,j->ni", c_nb, h_ned)
design = np.hstack([h_body, np.ones((len(df), 1))])
theta, *_ = np.linalg.lstsq(design, b, rcond=None)
t_fit = time.perf_counter()

a_sm, h_p = theta[:3].T, theta[3]
residual = b - design @ theta
print(f"samples {len(df)}")
print("A_sm", np.array2string(a_sm, precision=9))
print("H_p_nt", np.array2string(h_p, precision=3))
print(f"residual RMS per axis nT {np.sqrt((residual ** 2).mean(axis=0))}")
print(f"import_s {t_import - t0:.3f}")
print(f"read_csv_s {t_read - t_import:.3f}")
print(f"fit_s {t_fit - t_read:.3f}")
print(f"total_s {t_fit - t0:.3f}")

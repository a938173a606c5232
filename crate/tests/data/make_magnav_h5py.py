"""Writes magnav_h5py.h5, the HDF5 fixture of crate/tests/survey_formats.rs, with h5py (the HDF5
C library), as HDF5.jl and h5py lay out MagNav.jl's survey files: one flat dataset per field at
the root, chunked, shuffled and gzip-compressed, in the oldest file format (superblock 0, symbol
table groups: h5py's and HDF5.jl's default). Every value is exact in binary (integers, halves,
quarters) or a single correctly rounded product (k * 0.1), so the test recomputes them bit for
bit. The odd datasets (float32, int32, big-endian, a scalar, a string, a 2-D grid, a short one)
test the conversions and the skips.

Run: python3 make_magnav_h5py.py   (h5py 3.x; the committed file was written with HDF5 2.0.0)
"""
import h5py
import numpy as np

n = 300
k = np.arange(n, dtype=np.float64)
gz = dict(chunks=(64,), compression="gzip", compression_opts=4, shuffle=True)
with h5py.File("magnav_h5py.h5", "w", libver="earliest") as f:
    f.create_dataset("tt", data=k * 0.1, **gz)
    f.create_dataset("flux_b_x", data=20000.0 + 0.5 * k, **gz)
    f.create_dataset("flux_b_y", data=-3000.0 + 0.25 * (k % 40), **gz)
    f.create_dataset("flux_b_z", data=45000.0 - 0.75 * k, **gz)
    f.create_dataset("ins_roll", data=0.5 * (k % 21) - 5.0, **gz)
    f.create_dataset("ins_pitch", data=0.25 * (k % 13) - 1.5, **gz)
    f.create_dataset("ins_yaw", data=(3.5 * k) % 360.0, **gz)
    f.create_dataset("lat", data=45.25 + k / 1024.0, **gz)
    f.create_dataset("lon", data=np.full(n, -75.75), **gz)
    f.create_dataset("alt", data=(3000.0 + 0.5 * k).astype(np.float32), **gz)
    f.create_dataset("line", data=np.full(n, 1001, dtype=np.int32), **gz)
    f.create_dataset("mag_4_uc", data=(52000.0 + 0.25 * k).astype(">f8"))
    f.create_dataset("N", data=n)
    f.create_dataset("note", data="magcomp fixture")
    f.create_dataset("grid", data=np.zeros((10, 30)))
    f.create_dataset("short", data=np.zeros(7))

#!/usr/bin/env python3
"""OpenCV-Python baseline for `laserprof-peak detect --all-rows` (BENCHMARKS.md).

Each image: cv2.imread (full decode, BGR), the red channel of every row, numpy's per-row
argmax and a vectorised 3-point parabola around it; a row whose maximum is below --threshold
has no peak. A multiprocessing pool of --workers processes; the parent writes
path,row,location (empty for no peak) to --out. --centre-row: the centre row only.

    pip install opencv-python-headless numpy
    python3 crates/peak/dev/opencv_all_rows.py --workers 2 --threshold 120 --out all.csv DIR
"""
import argparse
import multiprocessing as mp
import os
import sys
import time

import cv2
import numpy as np


def row_peaks(job):
    path, threshold, centre_only = job
    img = cv2.imread(path, cv2.IMREAD_COLOR)
    if img is None:
        return path, np.zeros(0, dtype=np.int64), np.zeros(0)
    red = img[:, :, 2].astype(np.float64)
    rows = np.arange(red.shape[0])
    if centre_only:
        rows = rows[red.shape[0] // 2 : red.shape[0] // 2 + 1]
        red = red[rows]
    i = np.argmax(red, axis=1)
    inner = np.clip(i, 1, red.shape[1] - 2)
    l = red[np.arange(len(rows)), inner - 1]
    m = red[np.arange(len(rows)), inner]
    r = red[np.arange(len(rows)), inner + 1]
    den = l - 2.0 * m + r
    with np.errstate(divide="ignore", invalid="ignore"):
        delta = np.where(den < 0, 0.5 * (l - r) / den, 0.0)
    delta = np.where(inner == i, delta, 0.0)
    location = np.where(m >= threshold, i + delta, np.nan)
    return path, rows, location


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dir")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--threshold", type=float, default=120.0)
    ap.add_argument("--centre-row", action="store_true")
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    cv2.setNumThreads(1)
    paths = sorted(
        os.path.join(args.dir, f) for f in os.listdir(args.dir) if f.endswith(".png")
    )
    jobs = [(p, args.threshold, args.centre_row) for p in paths]
    start = time.perf_counter()
    with open(args.out, "w") as out, mp.Pool(args.workers) as pool:
        out.write("path,row,location\n")
        # imap keeps results in input order and memory flat in the number of images.
        for path, rows, location in pool.imap(row_peaks, jobs, chunksize=4):
            text = np.char.mod("%.17g", location).astype(object)
            text[np.isnan(location)] = ""
            out.writelines(f"{path},{row},{loc}\n" for row, loc in zip(rows, text))
    elapsed = time.perf_counter() - start
    print(f"{len(paths)} images in {elapsed:.3f} s: {len(paths) / elapsed:.1f} images/s", file=sys.stderr)


if __name__ == "__main__":
    main()

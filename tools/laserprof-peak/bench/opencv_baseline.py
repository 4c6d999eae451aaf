#!/usr/bin/env python3
"""OpenCV-Python baseline for `laserprof-peak detect` throughput (BENCHMARKS.md).

Each image: cv2.imread (full decode, BGR), the centre row's red channel, a numpy 3-point
parabola around the maximum sample. A multiprocessing pool of --workers processes.
Writes path,location to --out and prints images/s (pool wall time) to stderr.

    python3 opencv_baseline.py --workers 2 --out baseline.csv DIR
"""
import argparse
import multiprocessing as mp
import os
import sys
import time

import cv2
import numpy as np


def centre_row_peak(path):
    img = cv2.imread(path, cv2.IMREAD_COLOR)
    if img is None:
        return path, float("nan")
    red = img[img.shape[0] // 2, :, 2].astype(np.float64)
    i = int(np.argmax(red))
    if 0 < i < red.size - 1:
        l, m, r = red[i - 1], red[i], red[i + 1]
        den = l - 2.0 * m + r
        delta = 0.5 * (l - r) / den if den < 0 else 0.0
    else:
        delta = 0.0
    return path, i + delta


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dir")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    cv2.setNumThreads(1)
    paths = sorted(
        os.path.join(args.dir, f) for f in os.listdir(args.dir) if f.endswith(".png")
    )
    start = time.perf_counter()
    with mp.Pool(args.workers) as pool:
        results = pool.map(centre_row_peak, paths, chunksize=16)
    elapsed = time.perf_counter() - start
    with open(args.out, "w") as f:
        f.write("path,location\n")
        for p, loc in results:
            f.write(f"{p},{loc}\n")
    print(f"{len(paths)} images in {elapsed:.3f} s: {len(paths) / elapsed:.1f} images/s", file=sys.stderr)


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""OpenCV baseline for laserprof-jig's corners and intrinsics (dev-time only; CI needs none).

Usage:
  laserprof-sim chessboard --camera test --views 20 --out boards
  laserprof-jig corners boards/board_*.png --board 9x6 -o boards/corners.json
  laserprof-jig intrinsics --corners boards/corners.json --board 9x6 --square 20mm \
      --out boards/camera.json
  python3 tools/laserprof-jig/bench/opencv_baseline.py boards

Reads truth.json (laserprof-sim), runs cv2.findChessboardCorners + cv2.cornerSubPix
(winSize 11x11, as in OpenCV's tutorial) and cv2.calibrateCamera (5 coefficients) on the same
images, and prints one JSON object: corner RMS to the truth and intrinsics errors for OpenCV
and, when corners.json / camera.json are present, for laserprof.
Needs: pip install opencv-python-headless numpy
"""
import json
import os
import sys

import cv2
import numpy as np


def rms_to_truth(found, truth):
    # Nearest true corner for each found one (orderings may differ by the board's symmetry).
    d = np.linalg.norm(found[:, None, :] - truth[None, :, :], axis=2).min(axis=1)
    return float(np.sqrt(np.mean(d ** 2))), d


def main(folder):
    truth = json.load(open(os.path.join(folder, "truth.json")))
    cols, rows = truth["board"]["cols"], truth["board"]["rows"]
    square = truth["board"]["square"]
    k = truth["intrinsics"]
    size = (k["width"], k["height"])
    obj = np.zeros((cols * rows, 3), np.float32)
    obj[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * square
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-4)
    ocv_d, obj_pts, img_pts, found_n = [], [], [], 0
    for v in truth["views"]:
        img = cv2.imread(os.path.join(folder, v["image"]), cv2.IMREAD_GRAYSCALE)
        ok, c = cv2.findChessboardCorners(img, (cols, rows), None)
        if not ok:
            continue
        found_n += 1
        c = cv2.cornerSubPix(img, c, (11, 11), (-1, -1), crit)
        c2 = c.reshape(-1, 2).astype(np.float64)
        _, d = rms_to_truth(c2, np.array(v["corners"]))
        ocv_d.append(d)
        obj_pts.append(obj)
        img_pts.append(c.astype(np.float32))
    out = {"views": len(truth["views"]), "opencv_found": found_n}
    all_d = np.concatenate(ocv_d) if ocv_d else np.array([np.nan])
    out["opencv_corner_rms_px"] = float(np.sqrt(np.mean(all_d ** 2)))
    if found_n >= 3:
        rms, K, D, _, _ = cv2.calibrateCamera(obj_pts, img_pts, size, None, None,
                                              flags=cv2.CALIB_FIX_K3 * 0)
        out["opencv_calib_rms_px"] = rms
        out["opencv_err"] = {"fx": K[0, 0] - k["fx"], "fy": K[1, 1] - k["fy"],
                             "cx": K[0, 2] - k["cx"], "cy": K[1, 2] - k["cy"]}
    cj = os.path.join(folder, "corners.json")
    if os.path.exists(cj):
        ours = json.load(open(cj))
        by_name = {os.path.basename(r["image"]): r for r in ours["images"]}
        lp_d, lp_n = [], 0
        for v in truth["views"]:
            r = by_name.get(v["image"])
            if r and r.get("corners"):
                lp_n += 1
                _, d = rms_to_truth(np.array(r["corners"]), np.array(v["corners"]))
                lp_d.append(d)
        d = np.concatenate(lp_d) if lp_d else np.array([np.nan])
        out["laserprof_found"] = lp_n
        out["laserprof_corner_rms_px"] = float(np.sqrt(np.mean(d ** 2)))
    cam = os.path.join(folder, "camera.json")
    if os.path.exists(cam):
        c = json.load(open(cam))
        out["laserprof_calib_rms_px"] = c["rms_px"]
        out["laserprof_err"] = {n: c[n] - k[n] for n in ("fx", "fy", "cx", "cy")}
        out["laserprof_std"] = {n: c["std"][n] for n in ("fx", "fy", "cx", "cy")}
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main(sys.argv[1])

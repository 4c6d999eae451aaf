#!/usr/bin/env python3
"""Check laserprof-jig's exports load in OpenCV and mrcal and project alike (dev-time only).

Usage:
  laserprof-jig export camera.json --to opencv -o cam.yaml
  laserprof-jig export camera.json --to mrcal -o cam.cameramodel
  /usr/bin/python3 tools/laserprof-jig/bench/check_exports.py cam.yaml cam.cameramodel
Needs: python3-mrcal (Debian) and opencv-python-headless for the same interpreter, or either.
"""
import sys

import numpy as np

pts = np.array([[0.3, -0.2, 1.0], [-0.4, 0.3, 1.0], [0.0, 0.0, 1.0]])
out = {}
try:
    import cv2
    fs = cv2.FileStorage(sys.argv[1], cv2.FILE_STORAGE_READ)
    K, D = fs.getNode("camera_matrix").mat(), fs.getNode("distortion_coefficients").mat()
    out["opencv"] = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), K, D)[0].reshape(-1, 2)
except ImportError:
    pass
try:
    import mrcal
    m = mrcal.cameramodel(sys.argv[2])
    out["mrcal"] = mrcal.project(pts, *m.intrinsics())
    print("mrcal:", m.intrinsics()[0], m.imagersize())
except ImportError:
    pass
for k, v in out.items():
    print(k, v.tolist())
if len(out) == 2:
    print("max difference opencv vs mrcal (px):", float(np.abs(out["opencv"] - out["mrcal"]).max()))

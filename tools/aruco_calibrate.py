#!/usr/bin/env python3
"""Camera calibration: OpenCV against `recell calibrate camera` on the same photos.

Development-time only:

    pip install opencv-contrib-python-headless
    cargo run --release -p recell-vision --example charuco_views -- out/charuco_views
    python3 tools/aruco_calibrate.py out/charuco_views \
        crates/recell-vision/tests/data/opencv_files/charuco_5x7.toml

(or any folder of photos with its board file; truth.toml, when present, is
the camera that rendered them). OpenCV's side: CharucoDetector.detectBoard on
each photo (its ChArUco corners, sub-pixel), then cv2.calibrateCamera with
the same five-coefficient model (k1 k2 p1 p2 k3), which is what the removed
calibrateCameraCharuco did. recell's side: the release binary's JSON.
"""
import glob
import json
import os
import subprocess
import sys
import tomllib

import cv2
import numpy as np


def opencv_board(spec):
    dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, "DICT_" + spec["dictionary"].upper()))
    board = cv2.aruco.CharucoBoard((spec["columns"], spec["rows"]), spec["square_length"], spec["marker_length"],
                                   dictionary)
    board.setLegacyPattern(spec.get("legacy_pattern", False))
    return board


def main():
    folder, board_file = sys.argv[1], sys.argv[2]
    with open(board_file, "rb") as f:
        spec = tomllib.load(f)
    board = opencv_board(spec)
    detector = cv2.aruco.CharucoDetector(board)
    images = sorted(glob.glob(os.path.join(folder, "*.png")) + glob.glob(os.path.join(folder, "*.jpg")))
    objects, pixels, size = [], [], None
    for path in images:
        gray = cv2.imread(path, cv2.IMREAD_GRAYSCALE)
        size = gray.shape[::-1]
        corners, ids, _, _ = detector.detectBoard(gray)
        if ids is None or len(ids) < 6:
            print(f"OpenCV: {path}: {0 if ids is None else len(ids)} corners, not used")
            continue
        obj, img = board.matchImagePoints(corners, ids)
        objects.append(obj)
        pixels.append(img)
    rms, k, dist, _, _, std_intr, _, per_view = cv2.calibrateCameraExtended(objects, pixels, size, None, None)
    ocv = {"fx": k[0, 0], "fy": k[1, 1], "cx": k[0, 2], "cy": k[1, 2], "rms": rms, "views": len(objects),
           "k1": dist.ravel()[0]}
    out = subprocess.run(["cargo", "run", "--release", "-q", "--", "calibrate", "camera", "--board", board_file,
                          "--json"] + images, capture_output=True, text=True, check=True)
    doc = json.loads(out.stdout)
    cam = doc["camera"]
    ours = {"fx": cam["fx"], "fy": cam["fy"], "cx": cam["cx"], "cy": cam["cy"], "rms": doc["rms_px"],
            "views": len(doc["views"]), "k1": cam["distortion"]["k1"]}
    truth = None
    truth_file = os.path.join(folder, "truth.toml")
    if os.path.exists(truth_file):
        with open(truth_file, "rb") as f:
            t = tomllib.load(f)
        truth = {"fx": t["fx"], "fy": t["fy"], "cx": t["cx"], "cy": t["cy"], "rms": float("nan"), "views": len(images),
                 "k1": t.get("distortion", {}).get("k1", 0.0)}
    print(f"OpenCV {cv2.__version__}, {len(images)} photos")
    print(f"{'':10}" + "".join(f"{k:>12}" for k in ["fx", "fy", "cx", "cy", "k1", "RMS px", "views"]))
    for name, row in [("truth", truth), ("OpenCV", ocv), ("recell", ours)]:
        if row:
            print(f"{name:10}" + "".join(f"{row[k]:12.4f}" for k in ["fx", "fy", "cx", "cy", "k1", "rms"])
                  + f"{row['views']:12d}")
    for key in ["fx", "fy"]:
        print(f"recell {key} vs OpenCV: {100 * (ours[key] / ocv[key] - 1):+.3f} %"
              + (f", vs truth: recell {100 * (ours[key] / truth[key] - 1):+.3f} %, "
                 f"OpenCV {100 * (ocv[key] / truth[key] - 1):+.3f} %" if truth else ""))
    print(f"RMS: recell {ours['rms']:.4f} px, OpenCV {ocv['rms']:.4f} px (difference {ours['rms'] - ocv['rms']:+.4f})")
    print(f"OpenCV std dev fx {std_intr.ravel()[0]:.3f} px, recell {doc['std_dev']['fx']:.3f} px")


if __name__ == "__main__":
    main()

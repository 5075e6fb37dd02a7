#!/usr/bin/env python3
"""Compare recell's ArUco detector with OpenCV's on the evaluation set of
tools/aruco_evalset.py, in one run on one machine.

    python3 tools/aruco_eval.py --set /tmp/evalset

Both detectors run single-threaded (cv2.setNumThreads(1); recell's detector
has no threads) on the same decoded grayscale images; timing covers detection
only (OpenCV: ArucoDetector.detectMarkers; recell: examples/eval_dir.rs).
OpenCV runs twice: default parameters (no corner refinement) and with
CORNER_REFINE_SUBPIX. Poses: OpenCV by solvePnP(SOLVEPNP_IPPE_SQUARE) on its
corners, recell by its IPPE + refinement (solve_square).

Timing on a loaded machine: the three detectors run in alternating rounds
(--rounds, default 3: OpenCV default, OpenCV + SUBPIX, recell, then again),
five runs per image per round; an image's time is its fastest run over all
rounds (other processes only ever add time), and the table gives the median
over the images of each size, with the OpenCV/recell ratio. The load
average before and after is printed.

Metrics: recall on unoccluded and on occluded markers (a detection matches a
ground-truth marker of the same id whose corners are all within 5 px, any
other detection is a false positive), false positives on clutter images,
median and 90th-percentile corner error of matched unoccluded markers, and
median translation error of unoccluded markers at 0.8-1.2 m. Markers of a
hard set whose border a bar crosses ("crossed") count as unoccluded; their
recall is also given alone. Each detector's missed unoccluded markers are
classified by cause, the first that applies: "crossed border", "motion blur"
(4 px or more), "small" (side under 20 px), "steep tilt" (50 deg or more),
"other".
"""
import argparse
import json
import os
import subprocess
import time

import cv2
import numpy as np

aruco = cv2.aruco


def match(gt_markers, detections):
    """Returns (matched [(gt, det_corners, det_index)], false positives)."""
    used = set()
    matched = []
    for g in gt_markers:
        gc = np.array(g["corners"])
        for i, (mid, dc) in enumerate(detections):
            if i in used or mid != g["id"]:
                continue
            if np.linalg.norm(np.array(dc) - gc, axis=1).max() < 5.0:
                used.add(i)
                matched.append((g, np.array(dc), i))
                break
    return matched, len(detections) - len(used)


def cause(record, marker):
    """Why a marker is hard, the first that applies."""
    c = np.array(marker["corners"])
    side = float(np.mean(np.linalg.norm(c - np.roll(c, 1, axis=0), axis=1)))
    if marker.get("crossed"):
        return "crossed border"
    if record.get("motion_blur_px", 0.0) >= 4.0:
        return "motion blur"
    if side < 20.0:
        return "small"
    if marker["tilt_deg"] >= 50.0:
        return "steep tilt"
    return "other"


def summarise(name, records, per_image, poses, times):
    """times: fastest detection per image (ms)."""
    unocc = [m for r in records for m in r["markers"] if not m["occluded"]]
    occ = [m for r in records for m in r["markers"] if m["occluded"]]
    crossed = [m for m in unocc if m.get("crossed")]
    found_u = found_o = found_c = fp = fp_clutter = 0
    misses = {}
    corner_err = []
    trans_err = []
    for r in records:
        dets = per_image[r["image"]]
        matched, f = match(r["markers"], [(d[0], d[1]) for d in dets])
        fp += f
        if r["clutter"]:
            fp_clutter += f
        hit = {id(g) for g, _, _ in matched}
        for g in r["markers"]:
            if not g["occluded"] and id(g) not in hit:
                key = cause(r, g)
                misses[key] = misses.get(key, 0) + 1
        for g, dc, i in matched:
            if g["occluded"]:
                found_o += 1
                continue
            found_u += 1
            found_c += int(bool(g.get("crossed")))
            corner_err.extend(np.linalg.norm(dc - np.array(g["corners"]), axis=1).tolist())
            if 0.8 <= g["distance_m"] <= 1.2 and poses.get((r["image"], i)) is not None:
                trans_err.append(float(np.linalg.norm(np.array(poses[(r["image"], i)]) - np.array(g["tvec"]))))
    out = {
        "detector": name,
        "recall_unoccluded": found_u / max(1, len(unocc)),
        "recall_occluded": found_o / max(1, len(occ)),
        "recall_crossed": found_c / max(1, len(crossed)),
        "missed_unoccluded_by_cause": dict(sorted(misses.items())),
        "false_positives": fp,
        "false_positives_on_clutter": fp_clutter,
        "corner_error_median_px": float(np.median(corner_err)) if corner_err else None,
        "corner_error_p90_px": float(np.percentile(corner_err, 90)) if corner_err else None,
        "corner_error_p95_px": float(np.percentile(corner_err, 95)) if corner_err else None,
        "translation_error_median_mm_at_1m": float(np.median(trans_err)) * 1e3 if trans_err else None,
        "markers_at_1m": len(trans_err),
    }
    by_size = {}
    for r in records:
        by_size.setdefault(f"{r['width']}x{r['height']}", []).append(times[r["image"]])
    for size, ms in sorted(by_size.items()):
        out[f"median_ms_{size}"] = float(np.median(ms))
    out["median_ms_all"] = float(np.median([times[r["image"]] for r in records]))
    return out


def run_opencv(records, root, refine, cams):
    params = aruco.DetectorParameters()
    if refine:
        params.cornerRefinementMethod = aruco.CORNER_REFINE_SUBPIX
    det = aruco.ArucoDetector(aruco.getPredefinedDictionary(aruco.DICT_6X6_100), params)
    per_image, poses, times = {}, {}, {}
    s = 0.067 / 2
    obj = np.array([[-s, s, 0], [s, s, 0], [s, -s, 0], [-s, -s, 0]], np.float64)
    for r in records:
        img = cv2.imread(os.path.join(root, r["image"]), cv2.IMREAD_GRAYSCALE)
        runs = []
        for _ in range(5):
            t0 = time.perf_counter()
            corners, ids, _ = det.detectMarkers(img)
            runs.append((time.perf_counter() - t0) * 1e3)
        times[r["image"]] = min(runs)
        dets = []
        if ids is not None:
            for c, i in zip(corners, ids.flatten()):
                dets.append((int(i), c.reshape(4, 2).tolist()))
        per_image[r["image"]] = dets
        K = cams[(r["width"], r["height"])]
        for i, (_, c) in enumerate(dets):
            ok, rvec, tvec = cv2.solvePnP(obj, np.array(c, np.float64), K, None, flags=cv2.SOLVEPNP_IPPE_SQUARE)
            poses[(r["image"], i)] = tvec.reshape(-1).tolist() if ok else None
    return per_image, poses, times


def run_recell(records, root, sizes):
    """recell's detector through crates/recell-vision/examples/eval_dir.rs
    (release build; the same detector `recell markers detect|bench` runs)."""
    per_image, poses, times = {}, {}, {}
    for (w, h) in sizes:
        folder = os.path.join(root, f"{w}x{h}")
        out = subprocess.run(["cargo", "run", "-q", "--release", "-p", "recell-vision", "--example", "eval_dir", "--",
                              folder, os.path.join(root, f"camera_{w}x{h}.toml")],
                             check=True, capture_output=True, text=True).stdout
        for entry in json.loads(out)["images"]:
            key = os.path.relpath(entry["image"], root)
            per_image[key] = [(m["id"], m["corners"]) for m in entry["markers"]]
            for i, m in enumerate(entry["markers"]):
                poses[(key, i)] = m["tvec"]
            times[key] = entry["ms_min"]
    return per_image, poses, times


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--set", required=True)
    ap.add_argument("--rounds", type=int, default=3, help="alternating timing rounds of the three detectors")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    gt = json.load(open(os.path.join(args.set, "ground_truth.json")))
    records = gt["images"]
    sizes = sorted({(r["width"], r["height"]) for r in records})
    cams = {}
    for (w, h) in sizes:
        text = open(os.path.join(args.set, f"camera_{w}x{h}.toml")).read()
        vals = dict(line.split(" = ") for line in text.splitlines() if " = " in line)
        cams[(w, h)] = np.array([[float(vals["fx"]), 0, float(vals["cx"])], [0, float(vals["fy"]), float(vals["cy"])], [0, 0, 1]])
    rounds = args.rounds
    load_before = os.getloadavg()
    runs = {}  # detector -> (per_image, poses, fastest time per image)
    for _ in range(rounds):
        for name, refine in [("OpenCV default", False), ("OpenCV + SUBPIX", True), ("recell", None)]:
            if refine is None:
                per_image, poses, times = run_recell(records, args.set, sizes)
            else:
                per_image, poses, times = run_opencv(records, args.set, refine, cams)
            if name in runs:
                best = runs[name][2]
                times = {k: min(v, best[k]) for k, v in times.items()}
            runs[name] = (per_image, poses, times)
    load_after = os.getloadavg()
    results = []
    for name, (per_image, poses, times) in runs.items():
        label = name if name == "recell" else f"{name} ({cv2.__version__})"
        results.append(summarise(label, records, per_image, poses, times))
    for size in [f"{w}x{h}" for (w, h) in sizes] + ["all"]:
        key = f"median_ms_{size}"
        for r in results[:2]:
            r[f"opencv_over_recell_{size}"] = r[key] / results[2][key]
    print(f"load average before {load_before[0]:.2f}, after {load_after[0]:.2f} ({os.cpu_count()} cores); {rounds} rounds")
    unocc = sum(1 for r in records for m in r["markers"] if not m["occluded"])
    occ = sum(1 for r in records for m in r["markers"] if m["occluded"])
    crossed = sum(1 for r in records for m in r["markers"] if m.get("crossed"))
    print(f"{len(records)} images ({sum(r['clutter'] for r in records)} clutter), {unocc} unoccluded"
          f" ({crossed} with a crossed border) + {occ} occluded markers")
    print(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()

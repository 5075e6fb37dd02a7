#!/usr/bin/env python3
"""Build the ArUco evaluation set: rendered DICT_6X6_100 markers with exact
ground-truth corners, and clutter images without markers.

Development-time only (CI never runs it):

    pip install opencv-contrib-python-headless
    python3 tools/aruco_evalset.py --out /tmp/evalset [--per-size 60] [--clutter 20]

Per image: up to four 0.067 m markers on white paper (one cell of quiet
zone), 0.4-2.5 m from an ideal pinhole camera (RealSense D435 colour-like
intrinsics, 69 deg horizontal field of view), tilted up to 60 deg about a
random in-plane axis, turned at random about the normal; a textured
background with clutter (rectangles, checkerboards, text, blobs); lighting
gain and gradient; Gaussian blur (sigma 0-1.5 px); Gaussian noise (sigma
0-6 grey levels); one marker in four partly occluded by a blob.

Hard frames (both off by default, so older sets regenerate unchanged):
--motion-blur L adds a straight motion blur of 0-L px at a random angle to
every image; --crossed R lets a thin bar (0.3-0.8 cell wide, a
cable or a finger's edge) cross one side of the black border of a fraction R
of the markers that have no blob, reaching at most 1.5 cells inside
(flagged "crossed", counted as unoccluded: the bits stay readable within the
dictionary's error correction). --jpeg Q saves each image as JPEG at a
random quality from Q to 95 (8x8 block artefacts and ringing at the edges,
as a phone or webcam writes them) instead of PNG.

Markers are drawn by cv2.aruco.generateImageMarker and warped at 4x
resolution with cv2.warpPerspective, then area-averaged down (INTER_AREA), so
that the ground truth (cv2.projectPoints of the corners, OpenCV's pixel
convention: the top-left pixel's centre is (0, 0)) is exact to the
rendering. Writes <out>/<W>x<H>/NNNN.png, <out>/camera_<W>x<H>.toml and
<out>/ground_truth.json.
"""
import argparse
import json
import math
import os

import cv2
import numpy as np

aruco = cv2.aruco
SIDE_M = 0.067
SS = 4  # supersampling factor
SIZES = [(1280, 720), (1920, 1080)]
HFOV_DEG = 69.0
SRC_CELL = 64  # marker image pixels per cell


def camera(width, height):
    f = 0.5 * width / math.tan(math.radians(HFOV_DEG) / 2)
    return np.array([[f, 0, width / 2 - 0.5], [0, f, height / 2 - 0.5], [0, 0, 1]], dtype=np.float64)


def rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def background(rng, w, h, clutter_count):
    base = rng.uniform(90, 190)
    img = np.full((h, w), base, np.float32)
    # smooth texture
    small = rng.normal(0, 25, (h // 40 + 2, w // 40 + 2)).astype(np.float32)
    img += cv2.resize(small, (w, h), interpolation=cv2.INTER_CUBIC)
    img = np.clip(img, 0, 255).astype(np.uint8)
    for _ in range(clutter_count):
        kind = rng.integers(0, 5)
        x, y = int(rng.integers(0, w)), int(rng.integers(0, h))
        s = int(rng.integers(10, max(12, h // 4)))
        col = float(rng.uniform(0, 255))
        if kind == 0:
            pts = cv2.boxPoints(((x, y), (s, s * rng.uniform(0.3, 1.5)), rng.uniform(0, 180))).astype(np.int32)
            cv2.fillConvexPoly(img, pts, col)
        elif kind == 1:
            cell = int(rng.integers(4, 25))
            n = int(rng.integers(3, 9))
            for i in range(n):
                for j in range(n):
                    v = 20.0 if (i + j) % 2 else 230.0
                    cv2.rectangle(img, (x + i * cell, y + j * cell), (x + (i + 1) * cell - 1, y + (j + 1) * cell - 1), v, -1)
        elif kind == 2:
            cv2.putText(img, "".join(chr(int(c)) for c in rng.integers(65, 90, 6)), (x, y), cv2.FONT_HERSHEY_SIMPLEX,
                        rng.uniform(0.5, 3.0), col, int(rng.integers(1, 6)))
        elif kind == 3:
            cv2.circle(img, (x, y), s // 2, col, -1)
        else:
            cv2.line(img, (x, y), (int(rng.integers(0, w)), int(rng.integers(0, h))), col, int(rng.integers(1, 8)))
    return img.astype(np.float32)


def paper_image(dictionary, marker_id):
    cells = dictionary.markerSize + 2
    marker = aruco.generateImageMarker(dictionary, marker_id, cells * SRC_CELL, borderBits=1)
    return cv2.copyMakeBorder(marker, SRC_CELL, SRC_CELL, SRC_CELL, SRC_CELL, cv2.BORDER_CONSTANT, value=255)


def place_marker(rng, K, w, h, region):
    """A marker pose whose paper projects inside `region` (x0, y0, x1, y1)."""
    for _ in range(200):
        z = rng.uniform(0.4, 2.5)
        tilt = math.radians(rng.uniform(0, 60))
        axis_angle = rng.uniform(0, 2 * math.pi)
        spin = rng.uniform(0, 2 * math.pi)
        # Marker facing the camera: its z towards -z of the camera.
        R = rot_z(axis_angle) @ rot_x(tilt) @ rot_z(-axis_angle) @ rot_x(math.pi) @ rot_z(spin)
        cx = rng.uniform(region[0], region[2])
        cy = rng.uniform(region[1], region[3])
        t = np.linalg.inv(K) @ np.array([cx, cy, 1.0]) * z
        half = SIDE_M / 2 * (10 / 8)
        paper = np.array([[-half, half, 0], [half, half, 0], [half, -half, 0], [-half, -half, 0]])
        pts, _ = cv2.projectPoints(paper, cv2.Rodrigues(R)[0], t, K, None)
        pts = pts.reshape(-1, 2)
        if (pts[:, 0].min() > region[0] and pts[:, 1].min() > region[1] and pts[:, 0].max() < region[2]
                and pts[:, 1].max() < region[3]):
            return R, t, z, math.degrees(tilt)
    return None


def render(rng, K, w, h, img, dictionary, marker_id, R, t):
    half_paper = SIDE_M / 2 * (10 / 8)
    half = SIDE_M / 2
    rvec = cv2.Rodrigues(R)[0]
    paper = np.array([[-half_paper, half_paper, 0], [half_paper, half_paper, 0], [half_paper, -half_paper, 0],
                      [-half_paper, -half_paper, 0]])
    corners = np.array([[-half, half, 0], [half, half, 0], [half, -half, 0], [-half, -half, 0]])
    pp, _ = cv2.projectPoints(paper, rvec, t, K, None)
    gt, _ = cv2.projectPoints(corners, rvec, t, K, None)
    pp = pp.reshape(-1, 2)
    src_img = paper_image(dictionary, marker_id)
    p = src_img.shape[0]
    src = np.array([[-0.5, -0.5], [p - 0.5, -0.5], [p - 0.5, p - 0.5], [-0.5, p - 0.5]], np.float32)
    x0, y0 = int(max(0, math.floor(pp[:, 0].min()) - 2)), int(max(0, math.floor(pp[:, 1].min()) - 2))
    x1, y1 = int(min(w, math.ceil(pp[:, 0].max()) + 3)), int(min(h, math.ceil(pp[:, 1].max()) + 3))
    dst = ((pp - [x0, y0]) * SS + (SS - 1) / 2).astype(np.float32)
    H = cv2.getPerspectiveTransform(src, dst)
    size = ((x1 - x0) * SS, (y1 - y0) * SS)
    warped = cv2.warpPerspective(src_img.astype(np.float32), H, size, flags=cv2.INTER_LINEAR, borderValue=0)
    mask = cv2.warpPerspective(np.ones_like(src_img, np.float32), H, size, flags=cv2.INTER_LINEAR, borderValue=0)
    warped = cv2.resize(warped, (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA)
    mask = cv2.resize(mask, (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA)
    ink = 25 + warped * (235 - 25) / 255.0
    roi = img[y0:y1, x0:x1]
    img[y0:y1, x0:x1] = roi * (1 - mask) + ink * mask
    return gt.reshape(-1, 2), rvec.reshape(-1), t.reshape(-1)


def occlude(rng, img, corners):
    c = corners.mean(axis=0)
    side = np.linalg.norm(corners[1] - corners[0])
    edge = corners[int(rng.integers(0, 4))]
    centre = edge + (c - edge) * rng.uniform(0.0, 0.4)
    axes = (int(side * rng.uniform(0.15, 0.3)), int(side * rng.uniform(0.15, 0.35)))
    cv2.ellipse(img, (int(centre[0]), int(centre[1])), axes, rng.uniform(0, 180), 0, 360, float(rng.uniform(0, 255)), -1)


def cross_border(rng, img, corners):
    """A thin bar across one side of the border, from the paper margin to at
    most 1.5 cells inside the marker."""
    k = int(rng.integers(0, 4))
    a, b = corners[k], corners[(k + 1) % 4]
    c = corners.mean(axis=0)
    cell = np.linalg.norm(b - a) / 8.0
    along = a + (b - a) * rng.uniform(0.2, 0.8)
    inward = (c - along) / np.linalg.norm(c - along)
    start = along - inward * cell * rng.uniform(1.0, 1.5)
    end = along + inward * cell * rng.uniform(0.7, 1.5)
    tilt = rng.uniform(-0.4, 0.4) * cell
    end = end + np.array([-inward[1], inward[0]]) * tilt
    width = max(1, int(round(cell * rng.uniform(0.3, 0.8))))
    shade = float(rng.choice([rng.uniform(0, 60), rng.uniform(170, 255)]))
    sh = 4
    p0 = tuple(int(v) for v in np.round(start * (1 << sh)))
    p1 = tuple(int(v) for v in np.round(end * (1 << sh)))
    cv2.line(img, p0, p1, shade, width, cv2.LINE_AA, sh)


def motion_blur(rng, img, max_px):
    """A straight motion blur of 0-max_px px at a random angle (an
    anti-aliased line kernel)."""
    length = rng.uniform(0, max_px)
    angle = rng.uniform(0, math.pi)
    if length < 1.0:
        return img, length
    n = 2 * int(math.ceil(length / 2)) + 3
    kernel = np.zeros((n, n), np.uint8)
    half = np.array([math.cos(angle), math.sin(angle)]) * length / 2
    mid = np.array([n // 2, n // 2], np.float64)
    p0 = tuple(int(v) for v in np.round((mid - half) * 16))
    p1 = tuple(int(v) for v in np.round((mid + half) * 16))
    cv2.line(kernel, p0, p1, 255, 1, cv2.LINE_AA, 4)
    kernel = kernel.astype(np.float32)
    kernel /= kernel.sum()
    return cv2.filter2D(img, -1, kernel, borderType=cv2.BORDER_REFLECT), length


def finish(rng, img, w):
    gain = rng.uniform(0.55, 1.15)
    gradient = rng.uniform(-0.35, 0.35)
    ramp = 1 + gradient * (np.arange(w, dtype=np.float32) / w - 0.5)
    img *= gain * ramp[None, :]
    sigma = rng.uniform(0, 1.5)
    if sigma > 0.2:
        img = cv2.GaussianBlur(img, (0, 0), sigma)
    img += rng.normal(0, rng.uniform(0, 6), img.shape).astype(np.float32)
    return np.clip(np.round(img), 0, 255).astype(np.uint8), sigma


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    ap.add_argument("--per-size", type=int, default=60)
    ap.add_argument("--clutter", type=int, default=20)
    ap.add_argument("--seed", type=int, default=2024)
    ap.add_argument("--motion-blur", type=float, default=0.0, help="largest motion blur length (px)")
    ap.add_argument("--crossed", type=float, default=0.0, help="fraction of markers with a bar across the border")
    ap.add_argument("--jpeg", type=int, default=0,
                    help="save JPEG at a random quality from this to 95 instead of PNG (0: PNG)")
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    dictionary = aruco.getPredefinedDictionary(aruco.DICT_6X6_100)
    records = []
    for (w, h) in SIZES:
        K = camera(w, h)
        folder = os.path.join(args.out, f"{w}x{h}")
        os.makedirs(folder, exist_ok=True)
        with open(os.path.join(args.out, f"camera_{w}x{h}.toml"), "w") as f:
            f.write(f"# ideal pinhole used by tools/aruco_evalset.py\nwidth = {w}\nheight = {h}\n"
                    f"fx = {float(K[0, 0])!r}\nfy = {float(K[1, 1])!r}\ncx = {float(K[0, 2])!r}\ncy = {float(K[1, 2])!r}\n")
        for k in range(args.per_size + args.clutter):
            clutter_only = k >= args.per_size
            img = background(rng, w, h, int(rng.integers(10, 40)))
            markers = []
            if not clutter_only:
                regions = [(0, 0, w / 2, h / 2), (w / 2, 0, w, h / 2), (0, h / 2, w / 2, h), (w / 2, h / 2, w, h)]
                count = int(rng.integers(1, 5))
                ids = rng.choice(100, size=count, replace=False)
                for region, marker_id in zip(regions[:count], ids):
                    margin = 8
                    region = (region[0] + margin, region[1] + margin, region[2] - margin, region[3] - margin)
                    placed = place_marker(rng, K, w, h, region)
                    if placed is None:
                        continue
                    R, t, z, tilt = placed
                    gt, rvec, tvec = render(rng, K, w, h, img, dictionary, int(marker_id), R, t)
                    occluded = bool(rng.uniform() < 0.25)
                    if occluded:
                        occlude(rng, img, gt)
                    crossed = bool(args.crossed > 0 and not occluded and rng.uniform() < args.crossed)
                    if crossed:
                        cross_border(rng, img, gt)
                    markers.append({"id": int(marker_id), "corners": gt.tolist(), "distance_m": float(z),
                                    "tilt_deg": float(tilt), "occluded": occluded, "crossed": crossed,
                                    "rvec": rvec.tolist(), "tvec": tvec.tolist()})
            motion = 0.0
            if args.motion_blur > 0:
                img, motion = motion_blur(rng, img, args.motion_blur)
            img, blur = finish(rng, img, w)
            if args.jpeg > 0:
                # Drawn only when asked, so that PNG sets regenerate unchanged.
                quality = int(rng.integers(args.jpeg, 96))
                name = f"{w}x{h}/{k:04d}.jpg"
                cv2.imwrite(os.path.join(args.out, name), img, [cv2.IMWRITE_JPEG_QUALITY, quality])
            else:
                name = f"{w}x{h}/{k:04d}.png"
                cv2.imwrite(os.path.join(args.out, name), img)
            records.append({"image": name, "width": w, "height": h, "blur_sigma_px": blur, "motion_blur_px": motion, "clutter": clutter_only,
                            "markers": markers})
    with open(os.path.join(args.out, "ground_truth.json"), "w") as f:
        json.dump({"dictionary": "DICT_6X6_100", "marker_size_m": SIDE_M, "images": records}, f, indent=1)
    print(f"{len(records)} images in {args.out}")


if __name__ == "__main__":
    main()

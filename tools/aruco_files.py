#!/usr/bin/env python3
"""Make the OpenCV sample files that recell-vision's tests read.

Development-time only (the tests read the committed outputs, never Python):

    pip install opencv-contrib-python-headless
    python3 tools/aruco_files.py crates/recell-vision/tests/data/opencv_files

Writes, with OpenCV's own writers:

- dictionaries made by cv2.aruco.extendDictionary (3x3 to 8x8 bits, several
  counts) saved with Dictionary.writeDictionary, plain and under a name;
- DICT_6X6_100 saved the same way (to compare with the built-in table);
- for each, NAME.bits: OpenCV's bits of every marker, one marker per line
  (row-major, 1 = white), read off the image cv2.aruco.generateImageMarker
  draws, so the test compares with what a printed marker shows;
- one marker image per dictionary drawn by generateImageMarker (NAME_id.png);
- the header variants older OpenCV versions write (4.x: "%YAML:1.0" and
  "---"; 3.x: "%YAML:1.0" alone; the 3.x contrib tutorial file without
  maxCorrectionBits), made from the 5.x file by changing only the header;
- DetectorParameters written by writeDetectorParameters, with some values
  changed from the defaults, and a whole ArucoDetector.write file;
- ChArUco (new and legacy pattern) and grid boards drawn by
  Board.generateImage, with the recell board file describing each and
  OpenCV's ids in board order.
"""
import os
import sys

import cv2
import numpy as np

aruco = cv2.aruco


def write_dictionary(d, path, name=""):
    fs = cv2.FileStorage(path, cv2.FILE_STORAGE_WRITE)
    if name:
        d.writeDictionary(fs, name)
    else:
        d.writeDictionary(fs)
    fs.release()


def drawn_bits(d, marker_id):
    size = d.markerSize
    img = aruco.generateImageMarker(d, marker_id, size + 2, borderBits=1)
    return (img[1:-1, 1:-1] > 127).astype(np.uint8)


def write_bits(d, path):
    with open(path, "w") as f:
        for i in range(d.bytesList.shape[0]):
            f.write("".join(str(int(b)) for b in drawn_bits(d, i).flatten()) + "\n")


def main():
    out = sys.argv[1]
    os.makedirs(out, exist_ok=True)
    # (marker size, count, seed): small sets keep the files small.
    made = [(3, 6, 1), (4, 40, 2), (5, 60, 3), (6, 25, 4), (7, 12, 5), (8, 30, 6)]
    for size, count, seed in made:
        cv2.setRNGSeed(seed)
        d = aruco.extendDictionary(count, size)
        base = f"dict_{size}x{size}_{count}"
        write_dictionary(d, os.path.join(out, base + ".yml"))
        write_bits(d, os.path.join(out, base + ".bits"))
        img = aruco.generateImageMarker(d, count - 1, (size + 2) * 10, borderBits=1)
        cv2.imwrite(os.path.join(out, f"{base}_id{count - 1}.png"), img)
    # One written under a name (writeDictionary(fs, name)).
    cv2.setRNGSeed(7)
    d = aruco.extendDictionary(10, 5)
    write_dictionary(d, os.path.join(out, "named_5x5_10.yml"), "my_markers")
    write_bits(d, os.path.join(out, "named_5x5_10.bits"))
    # A predefined dictionary written out.
    d = aruco.getPredefinedDictionary(aruco.DICT_6X6_100)
    write_dictionary(d, os.path.join(out, "predefined_6x6_100.yml"))

    # Header variants of the 4x4 file.
    with open(os.path.join(out, "dict_4x4_40.yml")) as f:
        lines = f.read().splitlines()
    assert lines[0].startswith("%YAML") and lines[1] == "---"
    body = lines[2:]
    with open(os.path.join(out, "variant_opencv4.yml"), "w") as f:
        f.write("\n".join(["%YAML:1.0", "---"] + body) + "\n")
    with open(os.path.join(out, "variant_opencv3.yml"), "w") as f:
        f.write("\n".join(["%YAML:1.0"] + body) + "\n")
    with open(os.path.join(out, "variant_no_correction_bits.yml"), "w") as f:
        f.write("\n".join(["%YAML:1.0"] + [l for l in body if not l.startswith("maxCorrectionBits")]) + "\n")
    # OpenCV must read every variant back as the same dictionary.
    for v in ["variant_opencv4.yml", "variant_opencv3.yml", "variant_no_correction_bits.yml"]:
        fs = cv2.FileStorage(os.path.join(out, v), cv2.FILE_STORAGE_READ)
        back = aruco.Dictionary()
        assert back.readDictionary(fs.root()), v
        ref = aruco.Dictionary()
        fs2 = cv2.FileStorage(os.path.join(out, "dict_4x4_40.yml"), cv2.FILE_STORAGE_READ)
        ref.readDictionary(fs2.root())
        assert np.array_equal(back.bytesList, ref.bytesList), v

    # Detector parameters: defaults, and a tuned set.
    p = aruco.DetectorParameters()
    fs = cv2.FileStorage(os.path.join(out, "detector_params_default.yml"), cv2.FILE_STORAGE_WRITE)
    p.writeDetectorParameters(fs)
    fs.release()
    p.adaptiveThreshWinSizeMin = 5
    p.adaptiveThreshWinSizeMax = 33
    p.adaptiveThreshWinSizeStep = 8
    p.adaptiveThreshConstant = 9.0
    p.minMarkerPerimeterRate = 0.02
    p.polygonalApproxAccuracyRate = 0.05
    p.cornerRefinementMethod = aruco.CORNER_REFINE_SUBPIX
    p.errorCorrectionRate = 0.3
    p.perspectiveRemoveIgnoredMarginPerCell = 0.2
    p.maxErroneousBitsInBorderRate = 0.25
    p.useAruco3Detection = True
    fs = cv2.FileStorage(os.path.join(out, "detector_params_tuned.yml"), cv2.FILE_STORAGE_WRITE)
    p.writeDetectorParameters(fs)
    fs.release()
    # A whole detector (dictionary, detector and refine parameters in one file).
    det = aruco.ArucoDetector(aruco.getPredefinedDictionary(aruco.DICT_4X4_50), p)
    fs = cv2.FileStorage(os.path.join(out, "aruco_detector.yml"), cv2.FILE_STORAGE_WRITE)
    det.write(fs, "detector")
    fs.release()

    # Boards drawn by Board.generateImage, with the recell board files that describe them.
    boards = [
        ("charuco_5x7", aruco.CharucoBoard((5, 7), 0.04, 0.02, aruco.getPredefinedDictionary(aruco.DICT_6X6_250)),
         False, (500, 700), 'type = "charuco"\ncolumns = 5\nrows = 7\nsquare_length = 0.04\nmarker_length = 0.02\n'
         'dictionary = "6x6_250"\n'),
        ("charuco_4x6_legacy", aruco.CharucoBoard((4, 6), 0.05, 0.035, aruco.getPredefinedDictionary(aruco.DICT_5X5_100)),
         True, (400, 600), 'type = "charuco"\ncolumns = 4\nrows = 6\nsquare_length = 0.05\nmarker_length = 0.035\n'
         'dictionary = "5x5_100"\nlegacy_pattern = true\n'),
        ("grid_4x3", aruco.GridBoard((4, 3), 0.04, 0.01, aruco.getPredefinedDictionary(aruco.DICT_4X4_50),
                                     ids=np.arange(10, 22)),
         False, (400, 300), 'type = "grid"\ncolumns = 4\nrows = 3\nmarker_length = 0.04\nmarker_separation = 0.01\n'
         'dictionary = "4x4_50"\nfirst_id = 10\n'),
    ]
    for name, board, legacy, size, toml in boards:
        if legacy:
            board.setLegacyPattern(True)
        img = board.generateImage(size, marginSize=10, borderBits=1)
        cv2.imwrite(os.path.join(out, name + ".png"), img)
        with open(os.path.join(out, name + ".toml"), "w") as f:
            f.write(f"# made with OpenCV {cv2.__version__} by tools/aruco_files.py\n" + toml)
        with open(os.path.join(out, name + ".ids"), "w") as f:
            f.write(" ".join(str(int(i)) for i in board.getIds().ravel()) + "\n")
    print(f"OpenCV {cv2.__version__}: wrote {out}")


if __name__ == "__main__":
    main()

%YAML 1.2
---
nmarkers: 507154226942507
markersize: 3
maxCorrectionBits: 1
marker_0: "011110010"
marker_1: "100010111"
marker_2: "110100101"
marker_3: "100001101"
marker_4: "011001010"
marker_5: "000110101"

#!/usr/bin/env python3
"""Makes a directional test photo from an isotropic one: stretched FACTOR times along the direction
ANGLE (degrees, counter-clockwise from +x, y down), resampled bicubically with wrap-around, the
largest centred square. Needs numpy, pillow and scipy.

Usage: docs/stretch.py PHOTO OUT.png ANGLE FACTOR   (docs/QUALITY.md, "Directional models")
"""
import sys

import numpy as np
from PIL import Image
from scipy.ndimage import map_coordinates
src, out, angle, factor = sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4])
a = np.asarray(Image.open(src).convert("RGB")).astype(np.float64)
h, w, _ = a.shape
n = min(h, w)
t = np.deg2rad(angle)
d = np.array([np.cos(t), -np.sin(t)])  # direction in image coords (x right, y down; angle counter-clockwise)
p = np.array([-d[1], d[0]])
yy, xx = np.mgrid[0:n, 0:n].astype(np.float64)
X = np.stack([xx - n / 2, yy - n / 2], -1)
# output point q maps to source s = (q·d)/factor d + (q·p) p : stretched along d
s = (X @ d)[..., None] / factor * d + (X @ p)[..., None] * p
sx, sy = s[..., 0] + w / 2, s[..., 1] + h / 2
res = np.stack([map_coordinates(a[..., c], [sy, sx], order=3, mode="wrap") for c in range(3)], -1)
Image.fromarray(np.clip(res, 0, 255).round().astype(np.uint8)).save(out)

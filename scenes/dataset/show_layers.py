"""Contact sheet of one dataset frame's layers: RGB, depth, world normals, forward flow
(hue = direction, saturation = length) and object IDs, side by side.

    python3 scenes/dataset/show_layers.py scenes/dataset/out/frame_0010.exr scenes/dataset/out/frame_0010.png sheet.png

Needs `pip install OpenEXR numpy pillow`.
"""
import colorsys
import sys

import numpy as np
import OpenEXR
from PIL import Image


def main(exr_path, png_path, out_path):
    with OpenEXR.File(exr_path, separate_channels=True) as f:
        ch = {k: v.pixels for k, v in f.channels().items()}
    rgb = np.asarray(Image.open(png_path).convert("RGB"), dtype=np.float32) / 255.0
    z = ch["Z"]
    hit = np.isfinite(z)
    depth = np.zeros_like(z)
    if hit.any():
        lo, hi = z[hit].min(), z[hit].max()
        depth[hit] = 1.0 - (z[hit] - lo) / max(hi - lo, 1e-9)
    depth = np.dstack([depth] * 3)
    normal = np.dstack([ch["N." + c] for c in "XYZ"]) * 0.5 + 0.5
    normal[~hit] = 0.0
    fx, fy = ch["motion.forward.X"], ch["motion.forward.Y"]
    mag = np.hypot(fx, fy)
    scale = max(np.percentile(mag[hit], 99), 1e-6) if hit.any() else 1.0
    hue = (np.arctan2(fy, fx) / (2 * np.pi)) % 1.0
    sat = np.clip(mag / scale, 0, 1)
    flow = np.array([colorsys.hsv_to_rgb(h, s, 1.0) for h, s in zip(hue.ravel(), sat.ravel())]).reshape(rgb.shape)
    ids = ch["object_id"].astype(int)
    palette = np.array([[0, 0, 0], [0.55, 0.5, 0.45], [0.2, 0.6, 0.9], [0.9, 0.4, 0.2], [0.4, 0.8, 0.3]])
    seg = palette[np.clip(ids, 0, len(palette) - 1)]
    sheet = np.concatenate([rgb, depth, normal, flow, seg], axis=1)
    Image.fromarray((np.clip(sheet, 0, 1) * 255).astype(np.uint8)).save(out_path)


if __name__ == "__main__":
    main(*sys.argv[1:4])

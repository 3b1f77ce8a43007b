"""A plumb_bob lens in front of a cotnav dataset's pinhole camera, for the reference writers
(dataset_to_bag.py, dataset_to_tum.py): the raw images such a camera takes, and OpenCV's
rectification of them as the reference of the ingest tests."""

import numpy as np
from PIL import Image


class Lens:
    """A plumb_bob lens in front of the dataset's pinhole camera K: the raw image a camera with
    K and distortion D takes of the dataset's (pinhole) image, and OpenCV's rectification of it.
    Each raw pixel sees the pinhole pixel K * undistort(K^-1 * pixel) (cv2.undistortPointsIter);
    colour is sampled bilinearly, depth at the nearest pixel, black / 0 outside the image."""

    def __init__(self, cam: dict, shape, d):
        import cv2

        self.cv2 = cv2
        h, w = shape
        self.k = np.array([[cam["fx"], 0, cam["cx"]], [0, cam["fy"], cam["cy"]], [0, 0, 1]], dtype=np.float64)
        self.d = np.array(d, dtype=np.float64)
        grid = np.stack(np.meshgrid(np.arange(w), np.arange(h)), axis=-1).reshape(-1, 1, 2).astype(np.float64)
        criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
        ideal = cv2.undistortPointsIter(grid, self.k, self.d, None, self.k, criteria).reshape(h, w, 2)
        self.raw_maps = (ideal[..., 0].astype(np.float32), ideal[..., 1].astype(np.float32))
        self.rect_maps = cv2.initUndistortRectifyMap(self.k, self.d, None, self.k, (w, h), cv2.CV_32FC1)

    def distort(self, rgb: np.ndarray, name: str, out, depth: np.ndarray) -> np.ndarray:
        """The raw colour image of `rgb` (the raw depth of `depth` is kept in raw_depth); with
        `out`, also writes OUT/<name>-raw.png and OpenCV's rectification of both raw images as
        OUT/<name>.png and OUT/<name>-depth.png."""
        cv2 = self.cv2
        constant = dict(borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        raw = cv2.remap(rgb, *self.raw_maps, cv2.INTER_LINEAR, **constant)
        self.raw_depth = cv2.remap(depth.astype(np.uint16), *self.raw_maps, cv2.INTER_NEAREST, **constant)
        if out:
            out.mkdir(parents=True, exist_ok=True)
            Image.fromarray(raw).save(out / f"{name}-raw.png")
            Image.fromarray(cv2.remap(raw, *self.rect_maps, cv2.INTER_LINEAR, **constant)).save(out / f"{name}.png")
            rect_depth = cv2.remap(self.raw_depth, *self.rect_maps, cv2.INTER_NEAREST, **constant)
            Image.fromarray(rect_depth).save(out / f"{name}-depth.png")
        return raw

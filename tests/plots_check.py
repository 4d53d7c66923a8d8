"""What a written figure must be: a PNG of some size that is not blank."""

import numpy as np
from matplotlib.image import imread

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def check_png(path, min_side: int = 100):
    """Assert path is a PNG of at least min_side pixels a side whose colours vary (a blank or
    one-colour figure fails)."""
    raw = path.read_bytes()
    assert raw[:8] == PNG_MAGIC and len(raw) > 1000, path
    img = imread(path)
    assert img.ndim == 3 and img.shape[0] > min_side and img.shape[1] > min_side, img.shape
    assert float(np.var(img[..., :3])) > 1e-3, f"{path} looks blank"

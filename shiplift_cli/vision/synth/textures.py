"""Procedural, tileable floor textures (linear-RGB albedo images) and sRGB conversions.

Each generator returns a float32 image of shape (S, S, 3) in [0, 1] that wraps around at its
edges, so the renderer can sample it with ``cv2.remap(..., borderMode=cv2.BORDER_WRAP)`` over a
floor of any size. Kinds: ``noise`` (two colours mixed by 1/f noise), ``wood`` (planks with
grain), ``concrete`` (grey 1/f noise, speckles, stains), ``checker`` (tiles with grout) and
``color`` (one random colour with faint mottling). :func:`photo_texture` makes a floor of a
real photo instead (a desk, a table, a cloth: the backgrounds real cameras see), mirrored into a
seamless tile; :func:`photo_files` lists the photos of a recipe's sources.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np

from ...errors import FileFormatError, InputError
from ...io._image import load_image

__all__ = ["TEXTURE_KINDS", "make_texture", "fft_noise", "srgb_to_linear", "linear_to_srgb8",
           "photo_texture", "photo_files", "SKIMAGE_PHOTOS"]

TEXTURE_KINDS = ("noise", "wood", "concrete", "checker", "color")

# The photographs that ship inside scikit-image's data module (no download): real textures,
# objects and clutter to put under the bricks. The token ``skimage`` in a recipe's
# ``ground.photos`` stands for these.
SKIMAGE_PHOTOS = ("astronaut.png", "brick.png", "camera.png", "cell.png", "chelsea.png",
                  "chessboard_RGB.png", "clock_motion.png", "coffee.png", "coins.png",
                  "color.png", "grass.png", "gravel.png", "hubble_deep_field.jpg", "ihc.png",
                  "moon.png", "motorcycle_left.png", "motorcycle_right.png", "page.png",
                  "retina.jpg", "rocket.jpg", "text.png")
_PHOTO_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".webp")


_TO_LIN = None


def srgb_to_linear(c) -> np.ndarray:
    """sRGB values in [0, 1] to linear light (IEC 61966-2-1); large arrays through a 4096-entry
    table (error < 2e-4)."""
    global _TO_LIN
    c = np.asarray(c, dtype=np.float32)
    if c.size < 4096:
        return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4).astype(np.float32)
    if _TO_LIN is None:
        _TO_LIN = srgb_to_linear(np.linspace(0, 1, 4096, dtype=np.float32)[:4095]).tolist()
        _TO_LIN = np.array(_TO_LIN + [1.0], np.float32)
    q = c * np.float32(4095)
    q += np.float32(0.5)
    np.clip(q, 0, 4095, out=q)
    return np.take(_TO_LIN, q.astype(np.uint16))


_LUT_BITS = 12
_LUT = None


def linear_to_srgb8(x: np.ndarray, scale=1.0) -> np.ndarray:
    """Linear light ``x * scale`` (x >= 0; scale a number, or per channel when the last axis
    has 3) to sRGB uint8, saturating at 1, through a table of 4096 steps per unit.

    Scaling (OpenCV), saturation and rounding to uint16, then one table gather.
    """
    import cv2

    global _LUT
    if _LUT is None:
        lin = np.minimum(np.arange(65536, dtype=np.float64) / (2 ** _LUT_BITS - 1), 1)
        s = np.where(lin <= 0.0031308, 12.92 * lin, 1.055 * lin ** (1 / 2.4) - 0.055)
        _LUT = np.round(np.clip(s, 0, 1) * 255).astype(np.uint8)
    x = np.ascontiguousarray(x, dtype=np.float32)
    k = np.asarray(scale, np.float64) * (2 ** _LUT_BITS - 1)
    if k.ndim == 0:
        q = cv2.multiply(x.reshape(-1, 1), float(k), dtype=cv2.CV_16U)
    else:  # (OpenCV's float to uint16 output is slower than numpy's cast for 3 channels)
        q = cv2.multiply(x.reshape(-1, 1, 3), tuple(float(v) for v in k) + (0.0,))
        np.minimum(q, np.float32(65535), out=q)
        q = np.rint(q, out=q).astype(np.uint16)
    return np.take(_LUT, q.reshape(x.shape))


_FREQ: dict = {}


def fft_noise(rng: np.random.Generator, size: int, beta: float, *, channels: int = 1,
              low_cut: float = 1.0) -> np.ndarray:
    """Periodic 1/f^beta noise, shape (size, size[, channels]), zero mean and unit std."""
    import scipy.fft

    key = (size, low_cut)
    if key not in _FREQ:
        fy = np.fft.fftfreq(size)[:, None] * size
        fx = np.fft.rfftfreq(size)[None, :] * size
        f = np.sqrt(fx * fx + fy * fy)
        # log |f| where the band is kept; +inf below the low cut, so that the amplitude
        # exp(log|f| * (-beta / 2 - 0.5)) is 0 there (the exponent is always negative)
        _FREQ[key] = np.where(f >= low_cut, np.log(np.maximum(f, 1e-9)), np.inf).astype(
            np.float32)
    amp = np.exp(_FREQ[key] * np.float32(-max(beta, 0.0) / 2 - 0.5))
    out = []
    for _ in range(channels):
        spec = np.empty(amp.shape, np.complex64)
        spec.real = amp * rng.standard_normal(amp.shape, dtype=np.float32)
        spec.imag = amp * rng.standard_normal(amp.shape, dtype=np.float32)
        n = scipy.fft.irfft2(spec, s=(size, size), workers=1)
        out.append((n - n.mean()) / (n.std() + 1e-12))
    a = np.stack(out, axis=-1).astype(np.float32)
    return a if channels > 1 else a[..., 0]


def _rand_srgb(rng, lo=0.05, hi=0.95) -> np.ndarray:
    return rng.uniform(lo, hi, 3)


def _mix(a, b, t):
    """a (1 - t) + b t per channel, shape t.shape + (3,)."""
    t = t.astype(np.float32)
    return np.stack([a[k] + (b[k] - a[k]) * t for k in range(3)], axis=-1)


def _tint(lum: np.ndarray, rgb) -> np.ndarray:
    """A grey image (S, S) times a colour (3,), shape (S, S, 3), a channel at a time."""
    return np.stack([lum * np.float32(c) for c in rgb], axis=-1)


def make_texture(kind: str, rng: np.random.Generator, size: int = 512) -> np.ndarray:
    """A tileable floor albedo texture of ``kind`` (one of TEXTURE_KINDS), linear RGB float32."""
    f32 = np.float32
    if kind == "noise":
        t = 0.5 + 0.25 * fft_noise(rng, size, rng.uniform(1.0, 2.5))
        # two colours, half-way to grey: floors are seldom saturated
        a, b = (0.5 * _rand_srgb(rng) + 0.5 * rng.uniform(0.2, 0.8) for _ in range(2))
        srgb = _mix(a, b, np.clip(t, 0, 1))
    elif kind == "concrete":
        g = rng.uniform(0.35, 0.7)
        tint = np.array([1.0, 1.0, 1.0]) + rng.normal(0, 0.03, 3)
        n = (f32(0.06) * fft_noise(rng, size, rng.uniform(1.5, 2.2))
             + f32(0.04) * fft_noise(rng, size, 0.3)
             + f32(0.05) * np.minimum(fft_noise(rng, size, 2.5), 0))
        speck = (rng.random((size, size), dtype=f32) < 0.01) * f32(rng.uniform(-0.15, 0.1))
        srgb = _tint(np.clip(n + speck + f32(g), 0, 1), tint)
    elif kind == "wood":
        planks = int(rng.integers(4, 12))  # across the texture
        base = np.array([rng.uniform(0.45, 0.8), rng.uniform(0.3, 0.55), rng.uniform(0.15, 0.35)])
        yy = (np.arange(size, dtype=f32) / size)[:, None]            # planks run along x
        plank = np.floor(yy * planks).astype(int)
        shade = rng.uniform(0.8, 1.15, planks).astype(f32)[plank]
        warp = f32(0.15) * fft_noise(rng, size, 2.5)
        freq = int(rng.integers(20, 60))  # whole cycles across the texture: it tiles
        phase = freq * yy + f32(0.3) * warp + rng.uniform(0, 1, planks).astype(f32)[plank]
        grain = f32(0.5) + f32(0.5) * np.sin(f32(2 * np.pi) * phase)
        fibre = f32(0.05) * fft_noise(rng, size, 0.8)
        gap = np.abs(yy * planks - np.round(yy * planks)) < 0.012 * planks / 8
        lum = shade * (f32(0.85) + f32(0.15) * grain ** 3) + fibre
        lum = np.where(gap, f32(0.45), lum)
        srgb = _tint(lum, base)
    elif kind == "checker":
        n = int(rng.choice([2, 4, 6, 8, 10, 16]))
        a, b = _rand_srgb(rng), _rand_srgb(rng)
        cell_ix = np.arange(size) * n // size
        t = ((cell_ix[:, None] + cell_ix[None, :]) % 2).astype(f32)
        srgb = _mix(a, b, t)
        cell = size / n
        within = np.arange(size) % cell
        grout = np.minimum(within[:, None], within[None, :]) < rng.uniform(0, 0.04) * cell
        srgb[grout] = rng.uniform(0.3, 0.8)
        srgb += (f32(0.02) * fft_noise(rng, size, 1.5))[..., None]
    elif kind == "color":
        srgb = _tint(1 + f32(0.04) * fft_noise(rng, size, 2.0), _rand_srgb(rng))
    else:
        raise ValueError(f"unknown texture kind {kind!r}; use one of {TEXTURE_KINDS}")
    return srgb_to_linear(np.clip(srgb, 0, 1))


def photo_files(sources) -> tuple[str, ...]:
    """The photo files of a recipe's ``ground.photos``: folders (searched recursively for
    images) and the token ``skimage`` (:data:`SKIMAGE_PHOTOS`). Sorted, so a seed picks the
    same photo on every machine with the same files."""
    return _photo_files(tuple(str(s) for s in sources))


@lru_cache(maxsize=8)
def _photo_files(sources: tuple[str, ...]) -> tuple[str, ...]:
    out: list[str] = []
    for src in sources:
        if src == "skimage":
            import skimage.data

            root = Path(skimage.data.__file__).parent
            out += [str(root / n) for n in SKIMAGE_PHOTOS if (root / n).is_file()]
            continue
        p = Path(src).expanduser()
        if not p.is_dir():
            raise InputError(f"ground.photos: {src}: no such folder of photos; give a folder "
                             "of images or the token 'skimage'")
        found = sorted(str(f) for f in p.rglob("*") if f.suffix.lower() in _PHOTO_SUFFIXES)
        if not found:
            raise InputError(f"ground.photos: {src}: holds no images ({', '.join(_PHOTO_SUFFIXES)})")
        out += found
    return tuple(out)


@lru_cache(maxsize=64)
def _photo_linear(path: str, max_side: int = 1024) -> np.ndarray:
    """A photo as linear RGB float32, its long side at most ``max_side``. PNGs are decoded by
    Pillow, not by the project's one decoder (``io._image.load_image``, OpenCV): OpenCV's
    libpng prints a warning on stderr for every PNG with an odd colour profile (scikit-image's
    page.png), in every render worker; PNG is lossless, so both give the same pixels (checked
    on every PNG of :data:`SKIMAGE_PHOTOS`)."""
    import cv2

    if path.lower().endswith(".png"):
        from PIL import Image

        try:
            with Image.open(path) as im:
                bgr = np.asarray(im.convert("RGB"))[..., ::-1]
        except (OSError, ValueError) as exc:  # Pillow's UnidentifiedImageError is an OSError
            raise FileFormatError(f"{path}: not a readable image ({exc})") from None
    else:
        bgr = load_image(Path(path))
    r = max_side / max(bgr.shape[:2])
    if r < 1:
        bgr = cv2.resize(bgr, None, fx=r, fy=r, interpolation=cv2.INTER_AREA)
    return srgb_to_linear(bgr[..., ::-1].astype(np.float32) / 255.0)


def photo_texture(path: str, rng: np.random.Generator, size: int = 512) -> np.ndarray:
    """A seamless (size, size, 3) linear-RGB floor tile cut from the photo at ``path``.

    A random square crop (40-100 % of the short side), a random quarter turn and flip, then
    mirrored 2x2 ([A, A flipped left-right; A flipped up-down, A flipped both]) so that the
    tile wraps without seams, and resized to ``size``.
    """
    import cv2

    im = _photo_linear(path)
    h, w = im.shape[:2]
    side = max(8, int(min(h, w) * rng.uniform(0.4, 1.0)))
    y0, x0 = int(rng.integers(0, h - side + 1)), int(rng.integers(0, w - side + 1))
    a = np.rot90(im[y0:y0 + side, x0:x0 + side], int(rng.integers(4)))
    if rng.random() < 0.5:
        a = a[:, ::-1]
    a = cv2.resize(np.ascontiguousarray(a), (size // 2, size // 2), interpolation=cv2.INTER_AREA)
    top = np.concatenate([a, a[:, ::-1]], axis=1)
    return np.ascontiguousarray(np.concatenate([top, top[::-1]], axis=0), dtype=np.float32)

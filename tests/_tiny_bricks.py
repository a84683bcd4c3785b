"""A tiny detection dataset in the Ultralytics layout, drawn with cv2 (no renderer needed).

Coloured rotated rectangles with a darker top face ("bricks" in red, green, blue) on smooth noise
backgrounds, plus grey/yellow distractors; YOLO labels from the drawn pixels.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

COLORS_BGR = {0: (40, 40, 200), 1: (50, 170, 40), 2: (190, 90, 30)}  # red, green, blue


def draw_scene(rng: np.random.Generator, w: int = 320, h: int = 240, n_max: int = 4):
    import cv2

    base = rng.integers(60, 200, 3)
    noise = cv2.resize(rng.normal(0, 25, (h // 8, w // 8, 3)), (w, h))
    img = np.clip(base + noise + rng.normal(0, 4, (h, w, 3)), 0, 255).astype(np.uint8)
    boxes = []
    for _ in range(int(rng.integers(0, 2))):  # distractor
        c = (int(rng.integers(0, 256)),) * 3 if rng.random() < 0.5 else (40, 200, 220)
        cx, cy = rng.uniform(0, w), rng.uniform(0, h)
        cv2.circle(img, (int(cx), int(cy)), int(rng.uniform(8, 20)), c, -1)
    for _ in range(int(rng.integers(1, n_max + 1))):
        for _try in range(20):
            bw, bh = rng.uniform(30, 70), rng.uniform(16, 34)
            cx, cy = rng.uniform(bw / 2 + 2, w - bw / 2 - 2), rng.uniform(bh / 2 + 2, h - bh / 2 - 2)
            ang = rng.uniform(0, 180)
            pts = cv2.boxPoints(((cx, cy), (bw, bh), ang))
            x1, y1 = pts.min(0)
            x2, y2 = pts.max(0)
            if x1 < 0 or y1 < 0 or x2 >= w or y2 >= h:
                continue
            if all(x1 > b[3] or x2 < b[1] or y1 > b[4] or y2 < b[2] for b in boxes):
                break
        else:
            continue
        cls = int(rng.integers(0, 3))
        col = np.array(COLORS_BGR[cls]) * rng.uniform(0.8, 1.15)
        mask = np.zeros((h, w), np.uint8)
        cv2.fillPoly(mask, [pts.astype(np.int32)], 255)
        img[mask > 0] = np.clip(col, 0, 255).astype(np.uint8)
        ys, xs = np.nonzero(mask)
        boxes.append((cls, xs.min(), ys.min(), xs.max() + 1, ys.max() + 1))
    return img, boxes


def write_tiny_dataset(root, n_train: int = 16, n_val: int = 6, n_test: int = 4, seed: int = 0,
                       w: int = 320, h: int = 240) -> Path:
    import cv2

    root = Path(root)
    rng = np.random.default_rng(seed)
    for split, n in (("train", n_train), ("val", n_val), ("test", n_test)):
        (root / "images" / split).mkdir(parents=True, exist_ok=True)
        (root / "labels" / split).mkdir(parents=True, exist_ok=True)
        for i in range(n):
            img, boxes = draw_scene(rng, w, h)
            cv2.imwrite(str(root / "images" / split / f"{i:04d}.png"), img)
            rows = [f"{c} {(x1 + x2) / 2 / w:.6f} {(y1 + y2) / 2 / h:.6f} {(x2 - x1) / w:.6f} "
                    f"{(y2 - y1) / h:.6f}" for c, x1, y1, x2, y2 in boxes]
            (root / "labels" / split / f"{i:04d}.txt").write_text("\n".join(rows) + "\n")
    (root / "data.yaml").write_text(f"path: {root}\ntrain: images/train\nval: images/val\n"
                                    "test: images/test\nnames:\n  0: red\n  1: green\n  2: blue\n")
    return root

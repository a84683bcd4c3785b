"""The detector's evaluation sets: each one a recipe, a seed and a size, so that every figure of
the model card can be rendered again and scored (``benchmarks/detector_card.py``).

A set is rendered with ``shiplift dataset generate --recipe R --n N --split S --seed K --only
test``; its recipe digest is pinned here (and by a test), so a change of the renderer's recipe
that would change the images is caught before anyone compares figures across it. The real sets
are folders that are not shipped (``../shared/real/...``); they are scored when present.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .recipe import load_recipe

__all__ = ["RenderedSet", "RENDERED_SETS", "REAL_SETS", "set_recipe"]


@dataclass(frozen=True)
class RenderedSet:
    name: str
    recipe: str          # file name under datasets/
    n: int
    split: tuple[float, float, float]
    seed: int
    digest: str          # of the recipe with this dataset section (Recipe.digest)
    what: str

    def command(self, out: str) -> str:
        return (f"shiplift dataset generate --recipe datasets/{self.recipe} --out {out} "
                f"--n {self.n} --split {','.join(f'{x:g}' for x in self.split)} "
                f"--seed {self.seed} --imgsz 640 --only test")


RENDERED_SETS = (
    # digest 8831810af23a9d8e until the recipe gained hollow_stud_prob, 37da70ddaf04a65f until
    # it gained distractors.touch_prob, c340732056fa208e until the stack/on-end/upside-down
    # knobs (0 in all: the same images, diff -rq)
    RenderedSet("bricks1600", "bricks.yaml", 1600, (0.80, 0.08, 0.12), 0, "5c951f483bde2582",
                "the paper's view (nominal recipe), 192 test images; the card's run-14 row"),
    # wide_s31 (digest 6419245a7366e550) was this set with closed studs, until 2026-12-20;
    # e6457b2b095197a7 until the recipe gained distractors.touch_prob, 587f7d572a50fa3e until
    # the stack/on-end/upside-down knobs (0: the same images)
    RenderedSet("wide2_s31", "bricks_wide.yaml", 200, (0.0, 0.0, 1.0), 31, "a22e9a1833cf7e9c",
                "wrist and near views, photo floors from scikit-image only (no desk photo; "
                "the training renders of runs 16-22 had scikit-image floors too, beside the "
                "desk photos that --backgrounds adds), non-load Duplo in class colours, most "
                "studs hollow; 200 images"),
    RenderedSet("table_s43", "bricks_table.yaml", 200, (0.0, 0.0, 1.0), 43, "a53f65b1f4211562",
                "the paper's view over a cluttered table: loads stacked, on an end or on their "
                "studs, 2x2 Duplo in class colours against them, scikit-image floors (run 22 "
                "trained on this recipe with seed 41); 200 images"),
)

# name -> (folder relative to the repository's parent, split, what)
REAL_SETS = {
    "wrist_topdown": ("shared/real/wrist_topdown", "test",
                      "46 real wrist-camera photos, straight down at 15-20 cm (evaluation only)"),
    "desk_negatives": ("shared/real/desk_negatives/images", None,
                       "51 real photos without a brick (a training source of the wide model)"),
}


def set_recipe(s: RenderedSet, datasets_dir: Path):
    """The recipe a set is rendered from (its dataset section set), for its digest."""

    rec = load_recipe(Path(datasets_dir) / s.recipe)
    return rec.with_dataset(n=s.n, split=list(s.split), seed=s.seed, imgsz=640)

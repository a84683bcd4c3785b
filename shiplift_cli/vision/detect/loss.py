"""Training loss of the detector: task-aligned assignment (TOOD), CIoU + DFL box losses, BCE scores.

As in YOLOv8: each ground-truth box takes the ``topk`` anchors inside it with the highest
alignment ``t = s^alpha * IoU^beta`` (s: predicted score of the box's class, IoU of the predicted
box); an anchor claimed by several boxes keeps the one it overlaps most. Class targets are soft:
``t`` normalised so each box's best anchor gets that box's best IoU. Box losses (CIoU and the
distribution focal loss over the ``reg_max`` bins) are weighted by the targets.

Shapes: B images, N anchors, M boxes per image (padded), C classes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import torch.nn.functional as F

from .model import DetectorConfig, dfl_expectation, dist_to_xyxy, flatten_outputs, make_anchors

__all__ = ["LossWeights", "DetectionLoss", "box_iou_pairwise", "ciou"]


@dataclass(frozen=True)
class LossWeights:
    box: float = 7.5
    cls: float = 0.5
    dfl: float = 1.5
    topk: int = 10
    alpha: float = 0.5
    beta: float = 6.0


def box_iou_pairwise(a, b, eps: float = 1e-9):
    """IoU of boxes a (..., 4) and b (..., 4), x1 y1 x2 y2, elementwise over broadcast shapes."""
    lt = torch.maximum(a[..., :2], b[..., :2])
    rb = torch.minimum(a[..., 2:], b[..., 2:])
    inter = (rb - lt).clamp(min=0).prod(-1)
    area_a = (a[..., 2:] - a[..., :2]).clamp(min=0).prod(-1)
    area_b = (b[..., 2:] - b[..., :2]).clamp(min=0).prod(-1)
    return inter / (area_a + area_b - inter + eps)


def ciou(a, b, eps: float = 1e-7):
    """Complete IoU (Zheng et al. 2020) of boxes a and b (..., 4), x1 y1 x2 y2."""
    w1, h1 = a[..., 2] - a[..., 0], (a[..., 3] - a[..., 1]).clamp(min=eps)
    w2, h2 = b[..., 2] - b[..., 0], (b[..., 3] - b[..., 1]).clamp(min=eps)
    inter = ((torch.minimum(a[..., 2], b[..., 2]) - torch.maximum(a[..., 0], b[..., 0])).clamp(0)
             * (torch.minimum(a[..., 3], b[..., 3]) - torch.maximum(a[..., 1], b[..., 1])).clamp(0))
    union = w1 * h1 + w2 * h2 - inter + eps
    iou = inter / union
    cw = torch.maximum(a[..., 2], b[..., 2]) - torch.minimum(a[..., 0], b[..., 0])
    ch = torch.maximum(a[..., 3], b[..., 3]) - torch.minimum(a[..., 1], b[..., 1])
    c2 = cw ** 2 + ch ** 2 + eps
    rho2 = ((a[..., 0] + a[..., 2] - b[..., 0] - b[..., 2]) ** 2
            + (a[..., 1] + a[..., 3] - b[..., 1] - b[..., 3]) ** 2) / 4
    v = (4 / math.pi ** 2) * (torch.atan(w2 / h2) - torch.atan(w1 / h1)) ** 2
    with torch.no_grad():
        alpha = v / (v - iou + (1 + eps))
    return iou - (rho2 / c2 + v * alpha)


@torch.no_grad()
def assign(pd_scores, pd_boxes, anc_points, gt_labels, gt_boxes, mask_gt, w: LossWeights,
           eps: float = 1e-9):
    """Task-aligned assignment.

    Parameters
    ----------
    pd_scores : (B, N, C) predicted probabilities
    pd_boxes : (B, N, 4) predicted boxes [px]
    anc_points : (N, 2) anchor centres [px]
    gt_labels : (B, M) long; gt_boxes : (B, M, 4) [px]; mask_gt : (B, M) bool (real boxes)

    Returns
    -------
    target_boxes (B, N, 4), target_scores (B, N, C), fg_mask (B, N) bool
    """
    bsz, n, c = pd_scores.shape
    m = gt_boxes.shape[1]
    dev = pd_scores.device
    if m == 0:
        return (torch.zeros_like(pd_boxes), torch.zeros_like(pd_scores),
                torch.zeros((bsz, n), dtype=torch.bool, device=dev))
    # anchors whose centre lies inside a box: (B, M, N)
    lt = anc_points[None, None] - gt_boxes[:, :, None, :2]
    rb = gt_boxes[:, :, None, 2:] - anc_points[None, None]
    in_gt = (torch.cat((lt, rb), -1).amin(-1) > eps) & mask_gt[..., None]
    # alignment metric
    ious = box_iou_pairwise(gt_boxes[:, :, None, :], pd_boxes[:, None, :, :]).clamp(0)  # (B,M,N)
    lab = gt_labels.clamp(0, c - 1)
    sc = torch.gather(pd_scores.permute(0, 2, 1), 1, lab[..., None].expand(-1, -1, n))  # (B,M,N)
    align = sc.pow(w.alpha) * ious.pow(w.beta) * in_gt
    ious = ious * in_gt
    # top-k anchors per box
    k = min(w.topk, n)
    topv, topi = align.topk(k, dim=-1)
    pos = torch.zeros_like(align, dtype=torch.bool).scatter_(-1, topi, True) & in_gt & (align > 0)
    # early in training a box may have no anchor with a non-zero alignment: give it the anchors
    # inside it closest to its centre
    none = (pos.sum(-1) == 0) & mask_gt
    if none.any():
        ctr = (gt_boxes[..., :2] + gt_boxes[..., 2:]) / 2  # (B, M, 2)
        d = (anc_points[None, None] - ctr[:, :, None]).pow(2).sum(-1)  # (B, M, N)
        near = torch.where(in_gt, -d, torch.full_like(d, -1e18)).topk(k, dim=-1).indices
        extra = torch.zeros_like(pos).scatter_(-1, near, True) & in_gt & none[..., None]
        pos = pos | extra
    # an anchor claimed by several boxes keeps the box it overlaps most
    multi = pos.sum(1, keepdim=True) > 1  # (B,1,N)
    if multi.any():
        best = ious.argmax(1)  # (B, N)
        one = F.one_hot(best, m).permute(0, 2, 1).bool()
        pos = torch.where(multi, one & in_gt, pos)
    fg = pos.any(1)  # (B, N)
    gt_idx = pos.float().argmax(1)  # (B, N)
    bidx = torch.arange(bsz, device=dev)[:, None]
    t_boxes = gt_boxes[bidx, gt_idx]  # (B, N, 4)
    t_labels = lab[bidx, gt_idx]  # (B, N)
    t_scores = F.one_hot(t_labels, c).float() * fg[..., None]
    # normalise: per box, scale alignment so its max equals its max IoU
    align = align * pos
    max_align = align.amax(-1, keepdim=True)
    max_iou = (ious * pos).amax(-1, keepdim=True)
    norm = (align * max_iou / (max_align + eps)).amax(1)  # (B, N)
    t_scores = t_scores * norm[..., None]
    return t_boxes, t_scores, fg


class DetectionLoss:
    """Loss of a batch: ``loss(outs, targets)`` with raw outputs of :class:`Detector` and targets
    (K, 6) rows of (image index, class, x1, y1, x2, y2) in input pixels.

    Returns the total (scaled by the batch size, as YOLOv8) and a detached (3,) tensor of the box,
    class and DFL parts.
    """

    def __init__(self, cfg: DetectorConfig, weights: LossWeights = LossWeights()):
        self.cfg, self.w = cfg, weights

    def __call__(self, outs, targets):
        cfg, w = self.cfg, self.w
        r = cfg.reg_max
        bsz = outs[0].shape[0]
        dev = outs[0].device
        box_logits, cls_logits = flatten_outputs(outs, r)
        box_logits, cls_logits = box_logits.float(), cls_logits.float()
        shapes = [o.shape[2:] for o in outs]
        points, stride = make_anchors(shapes, cfg.strides, dev, torch.float32)
        pd_dist = dfl_expectation(box_logits, r)  # cells
        pd_boxes = dist_to_xyxy(points, pd_dist)  # cells
        # pad targets to (B, M, ...)
        if targets.numel():
            counts = torch.bincount(targets[:, 0].long(), minlength=bsz)
            m = int(counts.max())
        else:
            m = 0
        gt = torch.zeros((bsz, m, 5), device=dev)
        mask = torch.zeros((bsz, m), dtype=torch.bool, device=dev)
        if m:
            order = torch.argsort(targets[:, 0], stable=True)
            t = targets[order]
            bi = t[:, 0].long()
            start = torch.cumsum(counts, 0) - counts
            slot = torch.arange(len(t), device=dev) - start[bi]
            gt[bi, slot] = t[:, 1:6]
            mask[bi, slot] = True
        gt_labels, gt_boxes = gt[..., 0].long(), gt[..., 1:5]
        scores = cls_logits.sigmoid()
        t_boxes, t_scores, fg = assign(scores.detach(), (pd_boxes.detach() * stride), points * stride,
                                       gt_labels, gt_boxes, mask, w)
        ts_sum = t_scores.sum().clamp(min=1.0)
        loss_cls = F.binary_cross_entropy_with_logits(cls_logits, t_scores, reduction="sum") / ts_sum
        if fg.any():
            weight = t_scores.sum(-1)[fg]  # (F,)
            tb = t_boxes / stride  # cells
            iou = ciou(pd_boxes[fg], tb[fg])
            loss_box = ((1.0 - iou) * weight).sum() / ts_sum
            # DFL: targets are the ltrb distances of the assigned box in cells
            p = points[None].expand(bsz, -1, -1)[fg]
            tdist = torch.cat((p - tb[fg][:, :2], tb[fg][:, 2:] - p), -1).clamp(0, r - 1 - 0.01)
            logits = box_logits[fg].view(-1, r)
            tl = tdist.view(-1).long()
            wl = (tl + 1).float() - tdist.view(-1)
            dfl = (F.cross_entropy(logits, tl, reduction="none") * wl
                   + F.cross_entropy(logits, tl + 1, reduction="none") * (1 - wl))
            loss_dfl = (dfl.view(-1, 4).mean(-1) * weight).sum() / ts_sum
        else:
            loss_box = box_logits.sum() * 0.0
            loss_dfl = box_logits.sum() * 0.0
        parts = torch.stack((loss_box * w.box, loss_cls * w.cls, loss_dfl * w.dfl))
        return parts.sum() * bsz, parts.detach()

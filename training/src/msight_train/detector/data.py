"""COCO data for training: letterboxed (and augmented) samples as torch tensors.

Labels are read by the run-time loader (msight_edge_perception.detection.dataset), so training and
evaluation agree on classes and boxes. Each sample's randomness comes from (seed, epoch, index),
so a resumed run replays the same augmentations.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np
import torch
from torch.utils.data import Dataset

from msight_edge_perception.detection.dataset import CocoImage
from msight_train.detector.augment import AugmentConfig, augment_sample, letterbox_sample


class CocoDetection(Dataset):
    """Items: (image (3, H, W) float32 BGR 0-255, targets (n, 5) ``class, cx, cy, w, h`` in input pixels)."""

    def __init__(self, images: Sequence[CocoImage], input_hw: tuple[int, int], augment: AugmentConfig | None,
                 seed: int = 0, cache: bool = False, crop: int | None = None) -> None:  # fmt: skip
        self.images, self.input_hw, self.augment, self.seed = list(images), input_hw, augment, seed
        self.crop = crop  # random crop size (with augmentation only): train at the inference scale, cheaper
        self.epoch = 0
        self._cache: dict[int, tuple[np.ndarray, np.ndarray, tuple[int, int]]] | None = {} if cache else None

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch

    def __len__(self) -> int:
        return len(self.images)

    def _boxed(self, i: int) -> tuple[np.ndarray, np.ndarray, tuple[int, int]]:
        if self._cache is not None and i in self._cache:
            return self._cache[i]
        im = self.images[i]
        img = cv2.imread(str(im.path), cv2.IMREAD_COLOR)
        if img is None:
            raise OSError(f"cannot read training image {im.path}")
        sample = letterbox_sample(img, im.xyxy, self.input_hw)
        if self._cache is not None:
            self._cache[i] = sample
        return sample

    def __getitem__(self, i: int) -> tuple[torch.Tensor, torch.Tensor]:
        boxed, xyxy, content_hw = self._boxed(i)
        class_id = self.images[i].class_id
        keep = ~self.images[i].iscrowd
        xyxy, class_id = xyxy[keep], class_id[keep]
        if self.augment is not None:
            rng = np.random.default_rng([self.seed, self.epoch, i])
            boxed, xyxy, class_id = augment_sample(boxed, xyxy, class_id, content_hw, rng, self.augment, self.crop)
        cxcywh = np.concatenate([(xyxy[:, :2] + xyxy[:, 2:]) / 2, xyxy[:, 2:] - xyxy[:, :2]], 1)
        targets = np.concatenate([class_id[:, None].astype(np.float32), cxcywh], 1).astype(np.float32)
        image = torch.from_numpy(np.ascontiguousarray(boxed.transpose(2, 0, 1))).float()
        return image, torch.from_numpy(targets.reshape(-1, 5))


def collate(batch: list[tuple[torch.Tensor, torch.Tensor]]) -> tuple[torch.Tensor, list[torch.Tensor]]:
    return torch.stack([b[0] for b in batch]), [b[1] for b in batch]

"""Open-vocabulary target detection for real robots: GroundingDINO boxes, SAM-family masks, depth -> 3D.

The detection step of paper Section II-C, as in VLFM: GroundingDINO (transformers'
``GroundingDinoForObjectDetection`` + its processor) proposes boxes for the target phrase, filtered by the box
and text thresholds; a SAM-family model (transformers' ``SamModel`` + ``SamProcessor``) turns each box into a
mask; the masked depth is back-projected with the project's pinhole model into world points.
``detect_many`` looks for a whole vocabulary with multi-phrase prompts (the survey of the lifelong update).

MobileSAM is the paper's choice, but its TinyViT image encoder has no transformers implementation, so a
MobileSAM checkpoint is usable here only once converted to the ``SamModel`` layout; any SamModel checkpoint
(SAM ViT-B/L/H, or the compressed SlimSAM, which keeps SAM's architecture) works as it is.
"""

from __future__ import annotations

import inspect
from pathlib import Path

import numpy as np

from igv.core.observation import CameraConfig, Observation
from igv.perception.base import (
    Detection,
    Detector,
    TrustPolicy,
    check_camera_size,
    check_categories,
    check_observation,
    check_target,
)
from igv.perception.geometry import back_project
from igv.perception.hf_loading import resolve_device, resolve_model_source


def _check_unit(name: str, value: float) -> float:
    if not 0.0 <= value <= 1.0:
        raise ValueError(f"{name} must be in [0, 1], got {value}")
    return float(value)


def box_iou(box: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """IoU of one xyxy box against (N, 4) xyxy boxes."""
    x0 = np.maximum(box[0], boxes[:, 0])
    y0 = np.maximum(box[1], boxes[:, 1])
    x1 = np.minimum(box[2], boxes[:, 2])
    y1 = np.minimum(box[3], boxes[:, 3])
    inter = np.clip(x1 - x0, 0, None) * np.clip(y1 - y0, 0, None)
    area = (box[2] - box[0]) * (box[3] - box[1])
    areas = (boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1])
    return inter / np.maximum(area + areas - inter, 1e-12)


def non_max_suppression(boxes: np.ndarray, scores: np.ndarray, iou_threshold: float) -> np.ndarray:
    """Indices of the boxes kept by greedy NMS, best score first (GroundingDINO's queries overlap)."""
    order = np.argsort(-scores, kind="stable")
    keep: list[int] = []
    while len(order) > 0:
        best = order[0]
        keep.append(int(best))
        rest = order[1:]
        order = rest[box_iou(boxes[best], boxes[rest]) <= iou_threshold]
    return np.asarray(keep, dtype=np.int64)


class GroundingDinoSamDetector(Detector):
    """GroundingDINO + SAM detector over local checkpoints.

    grounding_model / sam_model: directories written by ``save_pretrained`` (model + processor), or hub ids
    with allow_download=True; camera: intrinsics used to back-project depth (the observation carries the
    pose); box_threshold / text_threshold: GroundingDINO's two thresholds (defaults of the GroundingDINO
    demo); nms_iou: overlap above which a lower-scored box is dropped; max_detections: cap per frame;
    trust: when a detection is flagged untrustworthy.
    """

    def __init__(
        self,
        grounding_model: str | Path,
        sam_model: str | Path,
        *,
        camera: CameraConfig | None = None,
        box_threshold: float = 0.35,
        text_threshold: float = 0.25,
        nms_iou: float = 0.5,
        max_detections: int = 10,
        trust: TrustPolicy | None = None,
        device: str = "auto",
        dtype: str | None = None,
        allow_download: bool = False,
    ) -> None:
        from transformers import AutoProcessor, GroundingDinoForObjectDetection, SamModel, SamProcessor

        self.box_threshold = _check_unit("box_threshold", box_threshold)
        self.text_threshold = _check_unit("text_threshold", text_threshold)
        self.nms_iou = _check_unit("nms_iou", nms_iou)
        if max_detections < 1:
            raise ValueError(f"max_detections must be >= 1, got {max_detections}")
        self.max_detections = int(max_detections)
        self.camera = camera or CameraConfig()
        self.trust = trust or TrustPolicy()
        self.device, self.dtype = resolve_device(device, dtype)
        gd = resolve_model_source(
            grounding_model, allow_download=allow_download, needs_tokenizer=True, what="GroundingDINO"
        )
        sam = resolve_model_source(
            sam_model, allow_download=allow_download, needs_tokenizer=False, what="SAM"
        )
        self.gd_processor = AutoProcessor.from_pretrained(gd.location, **gd.pretrained_kwargs())
        self.gd_model = GroundingDinoForObjectDetection.from_pretrained(
            gd.location, **gd.model_kwargs(self.dtype)
        )
        self.sam_processor = SamProcessor.from_pretrained(sam.location, **sam.pretrained_kwargs())
        self.sam_model = SamModel.from_pretrained(sam.location, **sam.model_kwargs(self.dtype))
        self.gd_model.to(self.device).eval()
        self.sam_model.to(self.device).eval()
        self._survey_labellers: dict[tuple[str, ...], object] = {}

    @staticmethod
    def phrase(target: str) -> str:
        """GroundingDINO's text format: lower-case phrases, each ended by a period."""
        return target.lower().strip().rstrip(".") + "."

    def boxes(self, rgb: np.ndarray, target: str) -> tuple[np.ndarray, np.ndarray]:
        """Thresholded, clipped, NMS-filtered target boxes (N, 4) xyxy pixels and scores (N,), best first."""
        import torch

        h, w = rgb.shape[:2]
        inputs = self.gd_processor(images=rgb, text=self.phrase(target), return_tensors="pt")
        inputs = {k: v.to(self.device) for k, v in inputs.items()}
        inputs["pixel_values"] = inputs["pixel_values"].to(self.dtype)
        with torch.inference_mode():
            outputs = self.gd_model(**inputs)
        outputs.logits = outputs.logits.float()
        outputs.pred_boxes = outputs.pred_boxes.float()
        post_process = self.gd_processor.post_process_grounded_object_detection
        # transformers < 4.51 calls the box threshold ``box_threshold``; later versions ``threshold``.
        params = inspect.signature(post_process).parameters
        box_key = "threshold" if "threshold" in params else "box_threshold"
        result = post_process(
            outputs,
            inputs["input_ids"],
            text_threshold=self.text_threshold,
            target_sizes=[(h, w)],
            **{box_key: self.box_threshold},
        )[0]
        boxes = result["boxes"].cpu().numpy().astype(np.float64).reshape(-1, 4)
        scores = result["scores"].cpu().numpy().astype(np.float64).reshape(-1)
        boxes[:, [0, 2]] = np.clip(boxes[:, [0, 2]], 0.0, w)
        boxes[:, [1, 3]] = np.clip(boxes[:, [1, 3]], 0.0, h)
        proper = (boxes[:, 2] > boxes[:, 0]) & (boxes[:, 3] > boxes[:, 1])
        boxes, scores = boxes[proper], scores[proper]
        keep = non_max_suppression(boxes, scores, self.nms_iou)[: self.max_detections]
        return boxes[keep], scores[keep]

    def masks(self, rgb: np.ndarray, boxes: np.ndarray) -> np.ndarray:
        """(N, H, W) bool SAM masks, one per box prompt (single-mask output)."""
        import torch

        h, w = rgb.shape[:2]
        if len(boxes) == 0:
            return np.zeros((0, h, w), dtype=bool)
        inputs = self.sam_processor(images=rgb, input_boxes=[boxes.tolist()], return_tensors="pt")
        with torch.inference_mode():
            out = self.sam_model(
                pixel_values=inputs["pixel_values"].to(self.device, self.dtype),
                input_boxes=inputs["input_boxes"].to(self.device, self.dtype),
                multimask_output=False,
            )
        masks = self.sam_processor.image_processor.post_process_masks(
            out.pred_masks.float().cpu(), inputs["original_sizes"], inputs["reshaped_input_sizes"]
        )[0]  # (N, 1, H, W) bool
        return masks[:, 0].numpy().astype(bool)

    def detect(self, obs: Observation, target: str) -> list[Detection]:
        """Detections of ``target`` with SAM masks, world points from depth and a trust flag, best first."""
        h, w = check_observation(obs, layers=("depth",))
        check_camera_size(self.camera, h, w)
        name = check_target(target)
        boxes, scores = self.boxes(obs.rgb, name)
        masks = self.masks(obs.rgb, boxes)
        detections = []
        for box, score, mask in zip(boxes, scores, masks, strict=True):
            points = back_project(obs.depth, mask, obs.camera, self.camera.hfov)
            trustworthy = self.trust.assess(mask, obs.depth[mask])
            detections.append(Detection(box, mask, float(score), name, points, trustworthy))
        return detections

    def detect_many(self, obs: Observation, categories) -> list[Detection]:
        """Detections of every category of ``categories`` (the survey, docs/lifelong.md), best first: the
        vocabulary joined into multi-phrase prompts ("chair. dining table. vase."), one GroundingDINO pass
        per prompt that fits the text encoder, each box named by its best phrase (the prior labeller's
        rule, ``GroundedSamLabeller.detections``: the same thresholds and per-category NMS, at most 50
        boxes a frame), then one batched SAM pass over the kept boxes."""
        h, w = check_observation(obs, layers=("depth",))
        check_camera_size(self.camera, h, w)
        names = tuple(check_categories(categories))
        labeller = self._survey_labellers.get(names)
        if labeller is None:
            from igv.perception.grounded_sam_labeller import GroundedSamLabeller

            labeller = self._survey_labellers[names] = GroundedSamLabeller(self, names)
        boxes, ids, scores = labeller.detections(obs.rgb)
        masks = self.masks(obs.rgb, boxes)
        detections = []
        for box, k, score, mask in zip(boxes, ids, scores, masks, strict=True):
            points = back_project(obs.depth, mask, obs.camera, self.camera.hfov)
            trustworthy = self.trust.assess(mask, obs.depth[mask])
            detections.append(Detection(box, mask, float(score), names[int(k)], points, trustworthy))
        return detections

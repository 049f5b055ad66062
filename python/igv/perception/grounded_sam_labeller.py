"""Per-pixel anchor labels from GroundingDINO + SAM over a vocabulary: the prior builder's real labeller.

The scene-graph builder (``igv.scene_graph.builder.SceneGraphBuilder``) needs, per frame, (H, W) category
ids into its category list (-1 = none) and (H, W) scores. :class:`GroundedSamLabeller` produces them from
the detector of the backend factory (``igv.perception.grounded_sam.GroundingDinoSamDetector``, its loaded
models): the vocabulary's phrases are joined into GroundingDINO prompts ("chair. dining table. vase.")
that fit the text encoder's ``max_text_len`` tokens (one forward pass per prompt); every query box gets,
per phrase, the largest token probability over the phrase's tokens (the token-to-phrase rule of
GroundingDINO's ``get_phrases_from_posmap``, resolved to one phrase); a box is kept when its best phrase
scores above both thresholds, then per-category NMS and a cap on the detections; SAM turns the kept boxes
into masks; each pixel takes the highest-scored mask covering it. Pixels farther than ``max_range`` (or
without a depth return) stay unlabelled: far masks localise poorly, as in the simulator's labeller.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from igv.core.observation import Observation
from igv.knowledge.categories import normalise_category
from igv.perception.base import check_observation
from igv.perception.grounded_sam import non_max_suppression


class GroundedSamLabeller:
    """A ``FrameLabeller`` over ``vocabulary`` (category names; the ids of ``label`` index it).

    detector: a loaded ``GroundingDinoSamDetector`` (its thresholds, NMS IoU, device and models are
    used); max_detections: cap per frame over the whole vocabulary; max_range: metres beyond which
    pixels stay unlabelled."""

    name = "grounded-sam"

    def __init__(
        self,
        detector,
        vocabulary: Sequence[str],
        *,
        max_detections: int = 50,
        max_range: float = 4.0,
    ) -> None:
        words = [str(w) for w in vocabulary]
        if not words:
            raise ValueError("the labeller's vocabulary is empty")
        if len(set(words)) != len(words):
            raise ValueError(f"the vocabulary repeats categories: {words}")
        if max_detections < 1:
            raise ValueError(f"max_detections must be >= 1, got {max_detections}")
        if not max_range > 0:
            raise ValueError(f"max_range must be > 0 m, got {max_range}")
        self.detector = detector
        self.categories = words
        self.phrases = [normalise_category(w) for w in words]
        self.max_detections = int(max_detections)
        self.max_range = float(max_range)
        self.prompts = self._prompts()

    # -- prompts --------------------------------------------------------------------------------------
    def _max_tokens(self) -> int:
        config = getattr(self.detector.gd_model, "config", None)
        return int(getattr(config, "max_text_len", 256))

    def _spans(self, text: str, members: list[int]) -> tuple[list[int], list[tuple[int, int]]]:
        """input ids of ``text`` and, per member phrase, its token positions [start, end)."""
        tokenizer = self.detector.gd_processor.tokenizer
        enc = tokenizer(text, return_offsets_mapping=True)
        offsets = enc["offset_mapping"]
        spans, cursor = [], 0
        for k in members:
            phrase = self.phrases[k]
            start = text.index(phrase, cursor)
            end = start + len(phrase)
            cursor = end
            tokens = [i for i, (a, b) in enumerate(offsets) if b > a and a >= start and b <= end]
            if not tokens:
                raise ValueError(f"category {self.categories[k]!r} ({phrase!r}) has no token in {text!r}")
            spans.append((tokens[0], tokens[-1] + 1))
        return list(enc["input_ids"]), spans

    def _prompts(self) -> list[tuple[str, list[int], list[tuple[int, int]]]]:
        """(prompt text, vocabulary indices, token spans) per GroundingDINO pass."""
        limit = self._max_tokens()
        prompts, members = [], []
        for k in range(len(self.phrases)):
            trial = members + [k]
            ids, _ = self._spans(self._text(trial), trial)
            if len(ids) <= limit:
                members = trial
                continue
            if not members:
                raise ValueError(
                    f"category {self.categories[k]!r} alone needs {len(ids)} tokens; "
                    f"the GroundingDINO model reads at most {limit}"
                )
            prompts.append(self._prompt(members))
            members = [k]
            ids, _ = self._spans(self._text(members), members)
            if len(ids) > limit:
                raise ValueError(
                    f"category {self.categories[k]!r} alone needs {len(ids)} tokens; "
                    f"the GroundingDINO model reads at most {limit}"
                )
        prompts.append(self._prompt(members))
        return prompts

    def _text(self, members: list[int]) -> str:
        return " ".join(f"{self.phrases[k]}." for k in members)

    def _prompt(self, members: list[int]):
        text = self._text(members)
        _, spans = self._spans(text, members)
        return text, list(members), spans

    # -- detection ------------------------------------------------------------------------------------
    def detections(self, rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(boxes (N, 4) xyxy pixels, category ids (N,), scores (N,)) over the vocabulary, best first."""
        import torch

        det = self.detector
        h, w = rgb.shape[:2]
        all_boxes, all_ids, all_scores = [], [], []
        for text, members, spans in self.prompts:
            inputs = det.gd_processor(images=rgb, text=text, return_tensors="pt")
            inputs = {k: v.to(det.device) for k, v in inputs.items()}
            inputs["pixel_values"] = inputs["pixel_values"].to(det.dtype)
            with torch.inference_mode():
                out = det.gd_model(**inputs)
            probs = torch.sigmoid(out.logits.float())[0].cpu().numpy()  # (Q, max_text_len)
            boxes = out.pred_boxes.float()[0].cpu().numpy().astype(np.float64)  # (Q, 4) cx, cy, w, h
            phrase = np.stack([probs[:, a:b].max(axis=1) for a, b in spans], axis=1)  # (Q, P)
            best = phrase.argmax(axis=1)
            score = phrase[np.arange(len(phrase)), best]
            keep = (score > det.box_threshold) & (score > det.text_threshold)
            xyxy = np.stack(
                [
                    (boxes[:, 0] - 0.5 * boxes[:, 2]) * w,
                    (boxes[:, 1] - 0.5 * boxes[:, 3]) * h,
                    (boxes[:, 0] + 0.5 * boxes[:, 2]) * w,
                    (boxes[:, 1] + 0.5 * boxes[:, 3]) * h,
                ],
                axis=1,
            )
            xyxy[:, [0, 2]] = np.clip(xyxy[:, [0, 2]], 0.0, w)
            xyxy[:, [1, 3]] = np.clip(xyxy[:, [1, 3]], 0.0, h)
            keep &= (xyxy[:, 2] > xyxy[:, 0]) & (xyxy[:, 3] > xyxy[:, 1])
            all_boxes.append(xyxy[keep])
            all_ids.append(np.asarray(members, dtype=np.int64)[best[keep]])
            all_scores.append(score[keep].astype(np.float64))
        boxes = np.concatenate(all_boxes).reshape(-1, 4)
        ids = np.concatenate(all_ids).astype(np.int64)
        scores = np.concatenate(all_scores)
        kept = []
        for cat in np.unique(ids):
            idx = np.flatnonzero(ids == cat)
            kept += idx[non_max_suppression(boxes[idx], scores[idx], det.nms_iou)].tolist()
        kept = np.asarray(kept, dtype=np.int64)
        order = kept[np.argsort(-scores[kept], kind="stable")][: self.max_detections]
        return boxes[order], ids[order], scores[order]

    def label(self, obs: Observation) -> tuple[np.ndarray, np.ndarray]:
        """(labels (H, W) int32 vocabulary ids, -1 = none; scores (H, W) float32 in [0, 1])."""
        h, w = check_observation(obs, layers=("depth",))
        labels = np.full((h, w), -1, dtype=np.int32)
        scores = np.zeros((h, w), dtype=np.float32)
        boxes, ids, box_scores = self.detections(obs.rgb)
        if len(boxes) == 0:
            return labels, scores
        masks = self.detector.masks(obs.rgb, boxes)
        if masks.shape != (len(boxes), h, w):
            raise ValueError(f"SAM returned masks {masks.shape}, expected ({len(boxes)}, {h}, {w})")
        for k in np.argsort(box_scores, kind="stable"):  # ascending: the best mask is painted last
            labels[masks[k]] = ids[k]
            scores[masks[k]] = box_scores[k]
        far = ~(np.isfinite(obs.depth) & (obs.depth <= self.max_range))
        labels[far] = -1
        scores[far] = 0.0
        return labels, scores

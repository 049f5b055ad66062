"""BLIP-2 image/text relevance (paper Section II-B): the scorer a real robot runs on a GPU workstation.

Uses transformers' ``Blip2ForImageTextRetrieval`` (the Q-Former retrieval heads of e.g.
``Salesforce/blip2-itm-vit-g``) with its ``Blip2Processor``. Two heads:

* ``mode="itc"`` (default, as VLFM): image-text contrastive score, the cosine between the projected text [CLS]
  feature and the best-matching of the 32 projected query features, in [-1, 1];
* ``mode="itm"``: image-text matching probability from the ITM head (softmax "match" class), in [0, 1].

All K prompts go through one forward pass (ITC: one image against K texts; ITM: the image repeated K times,
because the ITM head cross-attends each text to its own copy of the image features).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from igv.perception.base import ImageLike, VlmScorer, check_prompts, rgb_of
from igv.perception.hf_loading import resolve_device, resolve_model_source

MODES = ("itc", "itm")


class Blip2ItmScorer(VlmScorer):
    """sim_BLIP(I_t, Q_k) of eq. 6 from a local BLIP-2 retrieval checkpoint.

    model: directory written by ``save_pretrained`` (model + processor), or a hub id with allow_download=True;
    mode: "itc" cosine or "itm" probability; device: "auto" (CUDA fp16 if present, else CPU fp32), "cpu",
    "cuda[:N]" (RuntimeError when CUDA is absent); dtype: override ("float16", "bfloat16", "float32").
    """

    def __init__(
        self,
        model: str | Path,
        *,
        mode: str = "itc",
        device: str = "auto",
        dtype: str | None = None,
        allow_download: bool = False,
    ) -> None:
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        from transformers import Blip2ForImageTextRetrieval, Blip2Processor

        source = resolve_model_source(
            model, allow_download=allow_download, needs_tokenizer=True, what="BLIP-2"
        )
        self.mode = mode
        self.device, self.dtype = resolve_device(device, dtype)
        self.processor = Blip2Processor.from_pretrained(source.location, **source.pretrained_kwargs())
        self.model = Blip2ForImageTextRetrieval.from_pretrained(
            source.location, **source.model_kwargs(self.dtype)
        )
        self.model.to(self.device).eval()

    def scores(self, obs_or_image: ImageLike, prompts: list[str]) -> np.ndarray:
        """float32 (K,) ITC cosines or ITM match probabilities of the frame against each prompt."""
        import torch

        image = rgb_of(obs_or_image)
        texts = check_prompts(prompts)
        # ITM pairs each text with its own image row; ITC scores one image against all texts.
        images = [image] * len(texts) if self.mode == "itm" else [image]
        inputs = self.processor(images=images, text=texts, return_tensors="pt", padding=True, truncation=True)
        inputs = {k: v.to(self.device) for k, v in inputs.items()}
        inputs["pixel_values"] = inputs["pixel_values"].to(self.dtype)
        with torch.inference_mode():
            out = self.model(**inputs, use_image_text_matching_head=self.mode == "itm")
        logits = out.logits_per_image.float()
        if self.mode == "itm":
            sims = torch.softmax(logits, dim=-1)[:, 1]  # (K, 2) -> P(match)
        else:
            sims = logits[0]  # (1, K) cosine of the best query token per text
        return sims.cpu().numpy().astype(np.float32)

"""Where the real (transformers) perception models come from and which device they run on.

Nothing downloads unless the user asked: a model source is a local directory produced by ``save_pretrained``
(or a snapshot of a hub repository); a hub id is accepted only with ``allow_download=True``. A directory is
checked up front so that a half-copied model fails with the name of the missing file instead of a deep
transformers traceback.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

WEIGHT_FILES = (
    "model.safetensors",
    "model.safetensors.index.json",
    "pytorch_model.bin",
    "pytorch_model.bin.index.json",
)
# transformers >= 5 writes the image-processor settings into processor_config.json; older exports and hub
# snapshots carry preprocessor_config.json. Either one describes the preprocessing.
PROCESSOR_FILES = ("preprocessor_config.json", "processor_config.json")
TOKENIZER_FILES = ("tokenizer.json", "vocab.txt", "tokenizer.model")


@dataclass(frozen=True)
class ModelSource:
    """A resolved model location: what to pass to ``from_pretrained`` and whether it may hit the network."""

    location: str
    local: bool

    def pretrained_kwargs(self) -> dict[str, Any]:
        """Keyword arguments that keep ``from_pretrained`` offline for local directories."""
        return {"local_files_only": self.local}

    def model_kwargs(self, torch_dtype: Any) -> dict[str, Any]:
        """``from_pretrained`` arguments for a model: offline flag and dtype under this transformers' name."""
        import transformers

        major, minor = (int(p) for p in transformers.__version__.split(".")[:2])
        # transformers 4.56 renamed ``torch_dtype`` to ``dtype`` (the project allows >= 4.45).
        key = "dtype" if (major, minor) >= (4, 56) else "torch_dtype"
        return {**self.pretrained_kwargs(), key: torch_dtype}


def resolve_model_source(
    source: str | Path, *, allow_download: bool, needs_tokenizer: bool, what: str
) -> ModelSource:
    """Check a local model directory (config, weights, processor, tokenizer) or accept a hub id on request.

    Raises FileNotFoundError naming the missing file, or the missing directory when ``source`` is not a
    directory and downloads were not allowed.
    """
    path = Path(source).expanduser()
    if path.is_dir():
        missing = []
        if not (path / "config.json").is_file():
            missing.append("config.json")
        if not any((path / f).is_file() for f in WEIGHT_FILES):
            missing.append(" or ".join(WEIGHT_FILES[::2]))
        if not any((path / f).is_file() for f in PROCESSOR_FILES):
            missing.append(" or ".join(PROCESSOR_FILES))
        if needs_tokenizer and not any((path / f).is_file() for f in TOKENIZER_FILES):
            missing.append(" or ".join(TOKENIZER_FILES))
        if missing:
            raise FileNotFoundError(f"{what} model directory {path} is missing {'; '.join(missing)}")
        return ModelSource(str(path), local=True)
    if allow_download:
        return ModelSource(str(source), local=False)
    raise FileNotFoundError(
        f"{what} model directory {path} does not exist (pass allow_download=True to fetch {str(source)!r} "
        "from the Hugging Face hub; nothing is downloaded otherwise)"
    )


def resolve_device(device: str, dtype: str | None = None) -> tuple[Any, Any]:
    """Map a device request ("auto", "cpu", "cuda", "cuda:N") and dtype to torch objects.

    "auto" picks CUDA with float16 when a GPU is visible and CPU float32 otherwise. An explicit CUDA request
    without a usable GPU raises RuntimeError rather than silently running 100x slower on the CPU. float16 on
    the CPU is replaced by float32 with a warning (many CPU kernels lack half precision).
    """
    import torch

    if not isinstance(device, str):
        raise TypeError(
            f"device must be a string like 'auto', 'cpu' or 'cuda:0', got {type(device).__name__}"
        )
    if device == "auto":
        dev = torch.device("cuda" if torch.cuda.is_available() else "cpu")
    else:
        try:
            dev = torch.device(device)
        except RuntimeError as err:
            raise ValueError(f"device must be 'auto', 'cpu' or 'cuda[:N]', got {device!r}") from err
        if dev.type == "cuda":
            if not torch.cuda.is_available():
                raise RuntimeError(
                    f"device={device!r} requested but CUDA is not available (torch {torch.__version__}); "
                    "use device='cpu' or 'auto'"
                )
            if dev.index is not None and dev.index >= torch.cuda.device_count():
                raise RuntimeError(
                    f"device={device!r} requested but only {torch.cuda.device_count()} CUDA device(s) exist"
                )
        elif dev.type != "cpu":
            raise ValueError(f"device must be 'auto', 'cpu' or 'cuda[:N]', got {device!r}")
    dtypes = {"float16": torch.float16, "bfloat16": torch.bfloat16, "float32": torch.float32}
    if dtype is None:
        torch_dtype = torch.float16 if dev.type == "cuda" else torch.float32
    elif dtype in dtypes:
        torch_dtype = dtypes[dtype]
    else:
        raise ValueError(f"dtype must be one of {sorted(dtypes)} or None, got {dtype!r}")
    if dev.type == "cpu" and torch_dtype == torch.float16:
        warnings.warn("float16 requested on the CPU; using float32 instead", RuntimeWarning, stacklevel=2)
        torch_dtype = torch.float32
    return dev, torch_dtype

"""``igv prompts ...``: build and inspect multi-prompt sets (eq. 6). Heavy imports live in the commands."""

from __future__ import annotations

import os
from pathlib import Path

import typer

from igv.cli_errors import CleanErrorsGroup, fail, output_file

prompts_app = typer.Typer(
    help="Multi-prompt query sets for the VLM score map (eq. 6).", no_args_is_help=True, cls=CleanErrorsGroup
)


def default_cache_dir() -> Path:
    """``$IGV_CACHE_DIR`` or ``~/.cache/igv``: where LLM answers and embedding rows are cached."""
    return Path(os.environ.get("IGV_CACHE_DIR", Path.home() / ".cache" / "igv"))


def _parse_weights(text: str | None) -> tuple[float, ...] | None:
    if text is None:
        return None
    try:
        return tuple(float(part) for part in text.split(","))
    except ValueError as exc:
        raise typer.BadParameter(
            f"expected comma-separated numbers, got {text!r}", param_hint="--weights"
        ) from exc


@prompts_app.command("build")
def build(
    target: str = typer.Option(..., "--target", help="Target category, e.g. 'vase' or 'HousePlant'."),
    out: Path = typer.Option(..., "--out", help="Output JSON file."),
    llm_base_url: str | None = typer.Option(
        None, help="OpenAI-compatible API root, e.g. http://127.0.0.1:8000/v1."
    ),
    llm_model: str | None = typer.Option(None, help="Model name sent to the endpoint."),
    llm_api_key_env: str | None = typer.Option(None, help="Environment variable holding the API key."),
    llm_timeout: float = typer.Option(30.0, help="Request timeout in seconds."),
    embedder: str = typer.Option("minilm", help="Offline knowledge source: 'minilm' or 'numberbatch'."),
    model_dir: Path | None = typer.Option(
        None, help="Local sentence-transformers model (default: bundled MiniLM)."
    ),
    numberbatch: Path | None = typer.Option(
        None, help="Numberbatch .txt/.txt.gz (for --embedder numberbatch)."
    ),
    vocabulary: Path | None = typer.Option(
        None, help="JSON {rooms, furniture, objects} (default: ProcTHOR names)."
    ),
    weights: str | None = typer.Option(None, help="Comma-separated w_1..w_4 (default 0.4,0.25,0.2,0.15)."),
    top_rooms: int = typer.Option(2, min=1, help="Room types used in Q4."),
    top_furniture: int = typer.Option(2, min=1, help="Furniture types used in Q2."),
    top_objects: int = typer.Option(3, min=1, help="Co-occurring objects used in Q3."),
    cache_dir: Path | None = typer.Option(
        None, help="Cache folder (default $IGV_CACHE_DIR or ~/.cache/igv)."
    ),
) -> None:
    """Build the prompt set Q1..Q4 for TARGET from an LLM, or offline from the text embedder."""
    output_file(out)
    from igv.knowledge.categories import Vocabulary
    from igv.knowledge.llm import LLMConfig, LLMError, ask_context_knowledge
    from igv.knowledge.prompts import (
        DEFAULT_TEMPLATES,
        DEFAULT_WEIGHTS,
        build_prompt_set,
        derive_offline_knowledge,
        normalise_weights,
    )

    if (llm_base_url is None) != (llm_model is None):
        raise typer.BadParameter(
            "--llm-base-url and --llm-model must be given together", param_hint="--llm-model"
        )
    top_k = {"rooms": top_rooms, "furniture": top_furniture, "objects": top_objects}
    cache = cache_dir or default_cache_dir()
    try:
        # validated before any model loads or request is sent
        w = normalise_weights(_parse_weights(weights) or DEFAULT_WEIGHTS, len(DEFAULT_TEMPLATES))
    except ValueError as exc:
        raise typer.BadParameter(str(exc), param_hint="--weights") from exc
    try:
        if llm_base_url is not None and llm_model is not None:
            config = LLMConfig(
                base_url=llm_base_url, model=llm_model, api_key_env=llm_api_key_env, timeout_s=llm_timeout
            )
            knowledge = ask_context_knowledge(target, config, cache_dir=cache / "llm", top_k=top_k)
            source = f"llm:{llm_model}"
        else:
            from igv.knowledge.embeddings import make_embedder

            vocab = Vocabulary.from_json(vocabulary) if vocabulary is not None else Vocabulary.default()
            terms = [target, *vocab.rooms, *vocab.furniture, *vocab.objects]
            text_embedder = make_embedder(
                embedder,
                model_dir=model_dir,
                numberbatch_path=numberbatch,
                terms=terms,
                cache_dir=cache / "embeddings",
            )
            knowledge = derive_offline_knowledge(target, text_embedder, vocab, top_k=top_k)
            text_embedder.flush()
            source = f"offline:{text_embedder.name}"
        prompt_set = build_prompt_set(target, knowledge, source=source, weights=w)
    except LLMError as exc:  # the endpoint failed: not bad input, exit 1
        fail(exc, 1)
    except KeyError as exc:  # a target or term the knowledge source does not know
        fail(exc)
    prompt_set.save(out)
    for prompt, weight in zip(prompt_set.prompts, prompt_set.weights, strict=True):
        typer.echo(f"  {weight:.3f}  {prompt}")
    typer.echo(f"wrote {out} ({source})")


@prompts_app.command("show")
def show(path: Path = typer.Argument(..., help="A prompts.json written by 'igv prompts build'.")) -> None:
    """Print a prompt set's provenance, knowledge, prompts and weights."""
    from igv.knowledge.prompts import PromptSet

    prompt_set = PromptSet.load(path)
    typer.echo(f"target: {prompt_set.target}   source: {prompt_set.source}")
    if prompt_set.knowledge is not None:
        for key, values in prompt_set.knowledge.to_dict().items():
            typer.echo(f"  {key}: {', '.join(values)}")
    for k, (prompt, weight) in enumerate(zip(prompt_set.prompts, prompt_set.weights, strict=True), start=1):
        typer.echo(f"  Q{k}  w={weight:.3f}  {prompt}")

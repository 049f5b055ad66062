"""One error path for every ``igv`` command: bad input becomes ``error: <message>`` and exit code 2.

The loaders raise errors whose messages name the file, the line and the field: ``ProcthorFormatError``,
``EpisodeError``, ``ConfigError``, ``BenchError``, ``BagError``, ``SceneGraphFormatError`` (all
``ValueError``); reading a file raises ``OSError`` (missing, a folder, not gzip), ``EOFError`` (a
truncated gzip stream; the CLI framework would print only "Aborted.") or ``zlib.error`` (corrupt gzip).
:class:`CleanErrorsGroup`, the command group class of ``igv`` and of its sub-command groups, turns those
into one ``error:`` line on stderr and exit code 2, and a missing optional dependency (``ImportError``,
whose message carries the ``pip install 'igv[...]'`` hint) into exit code 3. Any other exception is a
bug and keeps its traceback. ``IGV_DEBUG=1`` shows the traceback of a mapped error as well.

Commands call :func:`output_file` / :func:`output_dir` on their ``--out`` before any work, so that a
folder given for a file (or a file for a folder) is refused before anything is computed or written.
"""

from __future__ import annotations

import os
import zlib
from pathlib import Path
from typing import NoReturn

import click
import typer
from typer.core import TyperGroup

BAD_INPUT = 2  # exit code of a bad argument or input file
MISSING_EXTRA = 3  # exit code of a missing optional dependency
USER_ERRORS: tuple[type[BaseException], ...] = (ValueError, OSError, EOFError, zlib.error)


class OutputPathError(ValueError):
    """An output path of the wrong kind (a folder where a file goes, or a file where a folder goes)."""


def error_message(exc: BaseException) -> str:
    """The exception as one line: a KeyError without its quotes, an OSError as "FILE: reason"."""
    if isinstance(exc, KeyError) and exc.args:
        text = str(exc.args[0])
    elif isinstance(exc, OSError) and exc.strerror and exc.filename is not None:
        text = f"{exc.filename}: {exc.strerror}"
    else:
        text = str(exc)
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    return "; ".join(lines) or type(exc).__name__


def fail(message: str | BaseException, code: int = BAD_INPUT) -> NoReturn:
    """Print ``error: MESSAGE`` on stderr and exit with ``code``."""
    text = error_message(message) if isinstance(message, BaseException) else message
    typer.echo(f"error: {text}", err=True)
    raise typer.Exit(code)


class CleanErrorsGroup(TyperGroup):
    """A typer command group whose commands report bad input in one line (see the module docstring)."""

    def invoke(self, ctx: click.Context):
        try:
            return super().invoke(ctx)
        except (click.exceptions.Exit, click.ClickException, click.exceptions.Abort):
            raise
        except ImportError as exc:
            _report(exc, MISSING_EXTRA)
        except USER_ERRORS as exc:
            _report(exc, BAD_INPUT)


def _report(exc: BaseException, code: int) -> NoReturn:
    if os.environ.get("IGV_DEBUG"):
        raise exc
    try:
        fail(exc, code)
    except typer.Exit as exit_:
        raise exit_ from exc


def output_file(path: Path | None, option: str = "--out") -> Path | None:
    """``path`` when a file can be written there: not a folder, and its parent not a file."""
    if path is None:
        return None
    if path.is_dir():
        raise OutputPathError(f"{option} {path} is a folder; give the path of the file to write")
    parent = _first_existing(path.parent)
    if parent is not None and not parent.is_dir():
        raise OutputPathError(f"{option} {path}: {parent} is a file, not a folder")
    return path


def output_dir(path: Path | None, option: str = "--out") -> Path | None:
    """``path`` when it is a folder or can be made one: not an existing file, nor inside one."""
    if path is None:
        return None
    existing = _first_existing(path)
    if existing is not None and not existing.is_dir():
        if existing == path:
            raise OutputPathError(f"{option} {path} is a file; give the path of a folder")
        raise OutputPathError(f"{option} {path}: {existing} is a file, not a folder")
    return path


def _first_existing(path: Path) -> Path | None:
    """``path`` or its nearest existing ancestor (None when none exists, e.g. a relative path's root)."""
    for candidate in (path, *path.parents):
        if candidate.exists():
            return candidate
    return None

"""IGV: active object search in homes that change over time (IGV-RRT)."""

__version__ = "0.1.0"


def native_core():
    """Import and return the native extension ``igv._core``; raises ImportError with a hint."""
    try:
        from igv import _core
    except ImportError as exc:  # pragma: no cover - exercised only on a broken install
        raise ImportError(
            "igv._core (the C++ extension) did not import: rebuild with `make install` "
            f"or `pip install .` ({exc})"
        ) from exc
    return _core

"""Host-side helpers shared by experiments and the CLI (files, reports, run metadata)."""

from jaxclutter.utils.io import atomic_write_bytes, atomic_write_json, atomic_write_text, run_metadata

__all__ = ["atomic_write_bytes", "atomic_write_json", "atomic_write_text", "run_metadata"]

"""Host-side helpers shared by experiments, chapters and the CLI.

``io`` (atomic writes), ``bench`` (the timer and the machine description), ``report`` (progress,
metrics JSON, Markdown tables, figures, the run report), ``shards``, ``data``, ``se3``.
"""

from jaxclutter.utils.io import atomic_write_bytes, atomic_write_json, atomic_write_text

__all__ = ["atomic_write_bytes", "atomic_write_json", "atomic_write_text"]

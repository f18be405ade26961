"""One sharded dataset format for every chapter: atomic NPZ shards, a checksummed manifest, resume,
and a reader that streams selected keys shard by shard (host-side; never traced).

On-disk format (a folder):

* ``shard_00000.npz``, ``shard_00001.npz``, ...: one NPZ file per shard (``np.load``-able, written
  atomically through :func:`jaxclutter.utils.io.atomic_write_bytes`). It holds

  - *row arrays*: the samples, all with the same leading size ``rows`` (e.g. ``pc`` (rows, N, 4),
    ``collision`` (rows,)); only these are streamed and concatenated by the reader;
  - *extra arrays*: anything else of the shard (per-scene tables, a JSON string);
  - ``meta``: a JSON string ``{"format": FORMAT, "kind", "config_hash", "shard", "rows", ...}`` (plus
    the writer's own entries), so a stray file of another dataset is recognised.

* ``manifest.json`` (written atomically after every shard):
  ``{"format": FORMAT, "kind", "config", "config_hash", "complete", "n_shards", "shards_done",
  "counts": {"rows", <summed shard stats>}, "shards": [{"index", "file", "rows", "sha256",
  "row_keys", "stats"}], <the dataset's own entries>}``. ``config`` is what decided the content
  (JSON); ``config_hash`` the first 16 hex digits of the sha256 of its sorted-key JSON; ``sha256`` the
  checksum of each shard file's bytes; ``complete`` true once every shard is written.

Writing (:class:`ShardWriter`, :func:`fill`): a shard is generated from (config, index) alone, so a
run stopped at any point and started again into the same folder keeps the finished shards (checksums
verified), adopts shards written but not yet in the manifest (their ``meta`` verified) and makes only
the missing ones. A folder of another config or kind, a shard whose bytes do not match its checksum
and a file that is not a shard of this dataset are refused with one ``ValueError`` naming the file.

Reading (:class:`ShardReader`): verifies each shard's checksum on first read, loads only the keys
asked for (NPZ members are read lazily), streams fixed-size batches in a seeded shuffled order
(shard order and rows within the shards in memory) holding one shard (or ``shards_in_memory``) at a
time, and selects rows with a mask over the whole set, e.g. a split from :func:`group_split`, which
assigns whole groups (all samples of one scene) to train / validation / test.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path
from typing import Any, Callable, Iterator, Mapping, Sequence

import numpy as np

from jaxclutter.utils.io import atomic_write_bytes, atomic_write_json, npz_bytes
from jaxclutter.utils.report import Progress, silent

FORMAT = "jaxclutter.shards/1"
MANIFEST = "manifest.json"
_RESERVED = ("format", "kind", "config", "config_hash", "complete", "n_shards", "shards_done", "counts", "shards")


def config_hash(config: Mapping[str, Any]) -> str:
    """First 16 hex digits of the sha256 of ``config`` as sorted-key JSON."""
    return hashlib.sha256(json.dumps(config, sort_keys=True).encode()).hexdigest()[:16]


def shard_name(i: int) -> str:
    """File name of shard ``i``: ``shard_00007.npz``."""
    return f"shard_{i:05d}.npz"


def file_sha256(path: str | Path) -> str:
    """sha256 hex digest of a file's bytes (read in 1 MiB blocks)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


@dataclasses.dataclass(frozen=True, eq=False)
class ShardContent:
    """One shard before it is written.

    Attributes:
      rows: name -> array, all with the same leading size (the samples).
      extras: name -> array of other shapes (per-scene tables, JSON strings); not streamed.
      meta: JSON-able entries added to the shard's ``meta`` (seed, camera, ...).
      stats: JSON-able numbers (nested dicts allowed) summed over shards into ``counts``.
    """

    rows: Mapping[str, Any]
    extras: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    meta: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    stats: Mapping[str, Any] = dataclasses.field(default_factory=dict)


def _row_count(rows: Mapping[str, Any]) -> int:
    if not rows:
        raise ValueError("a shard needs at least one row array")
    sizes = {k: int(np.shape(v)[0]) if np.ndim(v) else -1 for k, v in rows.items()}
    n = next(iter(sizes.values()))
    bad = {k: s for k, s in sizes.items() if s != n}
    if bad or n < 0:
        raise ValueError(f"row arrays must share one leading size, got {sizes}")
    return n


def write_shard_file(folder: str | Path, kind: str, cfg_hash: str, index: int, content: ShardContent,
                     level: int | None = 1) -> dict[str, Any]:
    """Writes shard ``index`` atomically and returns its manifest entry (a picklable worker step).

    Args:
      folder: the dataset folder. kind: the dataset's kind tag. cfg_hash: its config hash.
      index: shard number. content: the arrays. level: NPZ deflate level (1: fast; None: store).
    """
    n = _row_count(content.rows)
    clash = (set(content.rows) & set(content.extras)) | ({"meta"} & (set(content.rows) | set(content.extras)))
    if clash:
        raise ValueError(f"shard array names must be unique and not 'meta', got {sorted(clash)} twice/reserved")
    meta = {**dict(content.meta), "format": FORMAT, "kind": kind, "config_hash": cfg_hash, "shard": int(index),
            "rows": n}
    arrays = {**{k: np.asarray(v) for k, v in content.rows.items()},
              **{k: np.asarray(v) for k, v in content.extras.items()}, "meta": np.asarray(json.dumps(meta))}
    data = npz_bytes(arrays, level=level)
    path = Path(folder) / shard_name(index)
    atomic_write_bytes(path, data)
    return {"index": int(index), "file": path.name, "rows": n, "sha256": hashlib.sha256(data).hexdigest(),
            "row_keys": sorted(content.rows), "stats": json.loads(json.dumps(dict(content.stats)))}


def read_shard(path: str | Path, *, kind: str | None = None, cfg_hash: str | None = None,
               keys: Sequence[str] | None = None, sha256: str | None = None) -> dict[str, np.ndarray]:
    """Loads a shard file (all arrays or ``keys``), refusing a corrupt or foreign one.

    Args:
      path: the ``.npz`` file.
      kind, cfg_hash: when given, the shard's ``meta`` must name this kind and config hash.
      keys: the arrays to load (None: all, ``meta`` included).
      sha256: when given, the file's checksum must equal it.

    Raises:
      FileNotFoundError: no such file. ValueError: checksum, NPZ/JSON structure, kind or config
      mismatch, or a missing key (the message names the file).
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"shard {path} does not exist")
    if sha256 is not None and file_sha256(path) != sha256:
        raise ValueError(f"shard {path} does not match its sha256 in {MANIFEST}: corrupt; delete it to regenerate")
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            want = list(z.files) if keys is None else list(keys)
            missing = [k for k in want if k not in z.files]
            arrays = {k: z[k] for k in want if k in z.files}
    except Exception as err:  # zip/npz/json errors all mean the same thing to the user
        raise ValueError(f"shard {path} is corrupt or not a jaxclutter shard ({type(err).__name__}: {err})") from None
    if missing:
        raise ValueError(f"shard {path} has no array(s) {missing}")
    if meta.get("format") != FORMAT:
        raise ValueError(f"shard {path} has format {meta.get('format')!r}, expected {FORMAT!r}")
    if kind is not None and meta.get("kind") != kind:
        raise ValueError(f"shard {path} is a {meta.get('kind')!r} shard, expected {kind!r}")
    if cfg_hash is not None and meta.get("config_hash") != cfg_hash:
        raise ValueError(f"shard {path} was made with config {meta.get('config_hash')}, "
                         f"not this config {cfg_hash}: use a new --out folder")
    return arrays


def read_manifest(folder: str | Path, *, kind: str | None = None, complete: bool = True) -> dict[str, Any]:
    """The manifest of a dataset folder (checked: format, ``kind``, and ``complete`` when asked)."""
    path = Path(folder) / MANIFEST
    if not path.exists():
        raise FileNotFoundError(f"no {MANIFEST} in {folder}")
    try:
        man = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise ValueError(f"manifest {path} is corrupt: {err}") from None
    if not isinstance(man, dict) or man.get("format") != FORMAT:
        raise ValueError(f"manifest {path} is not a {FORMAT} manifest")
    if kind is not None and man.get("kind") != kind:
        raise ValueError(f"manifest {path} describes a {man.get('kind')!r} dataset, expected {kind!r}")
    if complete and not man.get("complete"):
        raise ValueError(f"dataset {folder} is incomplete ({man.get('shards_done')} shards done): "
                         "rerun its generation to finish it")
    return man


def _add_counts(total: dict, stats: Mapping) -> dict:
    for k, v in stats.items():
        if isinstance(v, Mapping):
            total[k] = _add_counts(dict(total.get(k, {})), v)
        elif isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool):
            total[k] = total.get(k, 0) + v
    return total


class ShardWriter:
    """Writes (or resumes) a sharded dataset in ``folder``.

    Opening verifies what the folder holds: a manifest of another kind or config is refused, listed
    shards are checked against their sha256, shard files missing from the manifest (a run stopped
    between shard and manifest) are adopted after their ``meta`` is verified; a listed shard whose
    file is gone is simply made again.

    Args:
      folder: dataset folder (created).
      kind: a tag of the dataset family ("jaxclutter.collision/1").
      config: JSON-able dict of everything that decides the content.
      n_shards: shards planned (None: open-ended; fixed by :meth:`finish`).
      info: JSON-able entries for the manifest's top level (camera, units, ...).
      summary: ``summary(counts) -> dict`` of derived top-level entries (class balance, ...).
    """

    def __init__(self, folder: str | Path, kind: str, config: Mapping[str, Any], *, n_shards: int | None = None,
                 info: Mapping[str, Any] | None = None,
                 summary: Callable[[dict[str, Any]], Mapping[str, Any]] | None = None):
        self.folder = Path(folder)
        if self.folder.exists() and not self.folder.is_dir():
            raise ValueError(f"dataset folder {self.folder} exists and is not a folder")
        self.folder.mkdir(parents=True, exist_ok=True)
        self.kind = kind
        self.config = json.loads(json.dumps(dict(config)))
        self.config_hash = config_hash(self.config)
        self.n_shards = n_shards
        self.info = json.loads(json.dumps(dict(info or {})))
        self.summary = summary
        clash = set(self.info) & set(_RESERVED)
        if clash:
            raise ValueError(f"manifest info may not use the reserved names {sorted(clash)}")
        self.done: dict[int, dict[str, Any]] = {}
        self._resume()
        self._write_manifest()

    @property
    def manifest_path(self) -> Path:
        return self.folder / MANIFEST

    def path(self, i: int) -> Path:
        return self.folder / shard_name(i)

    def has(self, i: int) -> bool:
        """True when shard ``i`` is finished (verified)."""
        return i in self.done

    def _resume(self) -> None:
        mpath = self.manifest_path
        if mpath.exists():
            old = read_manifest(self.folder, complete=False)
            if old.get("kind") != self.kind or old.get("config_hash") != self.config_hash:
                raise ValueError(f"{self.folder} holds a dataset with another config ({old.get('kind')} "
                                 f"{old.get('config_hash')} != {self.kind} {self.config_hash}): use a new --out folder")
            for e in old.get("shards", []):
                p = self.folder / e["file"]
                if not p.exists():
                    continue  # lost shard: made again
                if file_sha256(p) != e["sha256"]:
                    raise ValueError(f"shard {p} does not match its sha256 in {mpath}: corrupt; delete it to regenerate")
                self.done[int(e["index"])] = e
        for p in sorted(self.folder.glob("shard_*.npz")):  # written but not yet in the manifest
            stem = p.stem[len("shard_"):]
            if not stem.isdigit() or int(stem) in self.done:
                continue
            i = int(stem)
            arrays = read_shard(p, kind=self.kind, cfg_hash=self.config_hash)
            meta = json.loads(str(arrays.pop("meta")))
            if meta.get("shard") != i:
                raise ValueError(f"shard {p} holds shard index {meta.get('shard')}, not {i}")
            row_keys = sorted(k for k, v in arrays.items() if np.ndim(v) and np.shape(v)[0] == meta["rows"])
            self.done[i] = {"index": i, "file": p.name, "rows": int(meta["rows"]), "sha256": file_sha256(p),
                            "row_keys": row_keys, "stats": meta.get("stats", {})}

    def manifest(self, complete: bool | None = None) -> dict[str, Any]:
        """The manifest for the shards done so far."""
        entries = [self.done[i] for i in sorted(self.done)]
        counts = {"rows": sum(int(e["rows"]) for e in entries)}
        for e in entries:
            counts = _add_counts(counts, e.get("stats", {}))
        if complete is None:
            complete = self.n_shards is not None and len(entries) == self.n_shards
        derived = dict(self.summary(counts)) if self.summary else {}
        return {**self.info, **derived, "format": FORMAT, "kind": self.kind, "config": self.config,
                "config_hash": self.config_hash, "complete": bool(complete), "n_shards": self.n_shards,
                "shards_done": len(entries), "counts": counts, "shards": entries}

    def _write_manifest(self, complete: bool | None = None) -> dict[str, Any]:
        man = self.manifest(complete)
        atomic_write_json(self.manifest_path, man)
        return man

    def add(self, entry: Mapping[str, Any]) -> dict[str, Any]:
        """Records a shard written by :func:`write_shard_file` (e.g. in a worker); returns the manifest."""
        self.done[int(entry["index"])] = dict(entry)
        return self._write_manifest()

    def write(self, i: int, content: ShardContent, level: int | None = 1) -> dict[str, Any]:
        """Writes shard ``i`` (atomically), records it in the manifest and returns its entry."""
        if not (isinstance(i, (int, np.integer)) and i >= 0) or (self.n_shards is not None and i >= self.n_shards):
            raise ValueError(f"shard index must be in [0, {self.n_shards}), got {i!r}")
        content = dataclasses.replace(content, meta={**dict(content.meta), "stats": dict(content.stats)})
        entry = write_shard_file(self.folder, self.kind, self.config_hash, int(i), content, level)
        self.add(entry)
        return entry

    def read(self, i: int, keys: Sequence[str] | None = None) -> dict[str, np.ndarray]:
        """Arrays of finished shard ``i`` (checksum verified)."""
        if i not in self.done:
            raise ValueError(f"shard {i} of {self.folder} is not written yet")
        return read_shard(self.path(i), kind=self.kind, cfg_hash=self.config_hash, keys=keys,
                          sha256=self.done[i]["sha256"])

    def finish(self) -> dict[str, Any]:
        """Marks the dataset complete (all of shards 0 .. n-1 written) and returns the manifest."""
        n = self.n_shards if self.n_shards is not None else len(self.done)
        missing = [i for i in range(n) if i not in self.done]
        if missing or len(self.done) != n:
            raise ValueError(f"dataset {self.folder} cannot be finished: shards {missing} missing")
        self.n_shards = n
        return self._write_manifest(complete=True)


def _fill_job(args) -> dict[str, Any]:
    folder, kind, cfg_hash, i, make_shard, level = args
    content = make_shard(i)
    content = dataclasses.replace(content, meta={**dict(content.meta), "stats": dict(content.stats)})
    return write_shard_file(folder, kind, cfg_hash, i, content, level)


def fill(writer: ShardWriter, make_shard: Callable[[int], ShardContent], *, workers: int = 1,
         progress: Progress = silent, stage: str = "shards", level: int | None = 1) -> dict[str, Any]:
    """Makes every missing shard of ``0 .. writer.n_shards - 1`` and finishes the dataset.

    Args:
      writer: an open :class:`ShardWriter` with ``n_shards`` set.
      make_shard: ``i -> ShardContent``, deterministic in ``i`` (picklable when ``workers > 1``:
        a module-level function or a ``functools.partial`` of one).
      workers: processes ("spawn"); 1 runs in this process.
      progress: a :class:`~jaxclutter.utils.report.Progress`, called as ``progress(stage, shards_done,
        n_shards)`` once at the start and after each shard.
      stage: the stage name given to ``progress``.
      level: NPZ deflate level.

    Returns:
      the complete manifest.
    """
    if writer.n_shards is None:
        raise ValueError("fill needs a ShardWriter with n_shards set")
    todo = [i for i in range(writer.n_shards) if not writer.has(i)]
    jobs = [(writer.folder, writer.kind, writer.config_hash, i, make_shard, level) for i in todo]

    def record(entry):
        man = writer.add(entry)
        progress(stage, man["shards_done"], writer.n_shards)

    progress(stage, writer.manifest()["shards_done"], writer.n_shards)
    if workers > 1 and len(jobs) > 1:
        import multiprocessing as mp

        with mp.get_context("spawn").Pool(min(workers, len(jobs))) as pool:
            for entry in pool.imap_unordered(_fill_job, jobs):
                record(entry)
    else:
        for job in jobs:
            record(_fill_job(job))
    return writer.finish()


def group_split(groups: Any, fractions: Sequence[float], seed: int) -> np.ndarray:
    """Split labels (0, 1, 2, ...) that keep every group whole (all samples of a scene together).

    Groups are put in a seeded random order and cut where the running sample count crosses the
    cumulative ``fractions``, so the split sizes follow the fractions up to one group.

    Args:
      groups: (N,) group id of every sample (e.g. scene index).
      fractions: split fractions, positive, summing to 1 (e.g. (0.8, 0.1, 0.1)).
      seed: seed of the group order.

    Returns:
      (N,) int8 split label of every sample.
    """
    groups = np.asarray(groups)
    if groups.ndim != 1:
        raise ValueError(f"groups must be (N,), got shape {groups.shape}")
    fr = np.asarray(fractions, np.float64)
    if fr.ndim != 1 or fr.size < 1 or (fr <= 0).any() or abs(fr.sum() - 1.0) > 1e-9:
        raise ValueError(f"fractions must be positive and sum to 1, got {tuple(fractions)}")
    ids, inverse, sizes = np.unique(groups, return_inverse=True, return_counts=True)
    order = np.random.default_rng([seed, 7919]).permutation(len(ids))
    start = np.cumsum(sizes[order]) - sizes[order]  # samples before each group, in the seeded order
    cuts = np.cumsum(fr)[:-1] * len(groups)
    label_sorted = np.searchsorted(cuts, start, side="right").astype(np.int8)
    label = np.empty(len(ids), np.int8)
    label[order] = label_sorted
    return label[inverse]


class ShardReader:
    """Reads a complete sharded dataset: whole, by column, or streamed in shuffled batches.

    Args:
      folder: dataset folder. kind: required kind tag (None: any).
      verify: check each shard's sha256 the first time it is read.
    """

    def __init__(self, folder: str | Path, *, kind: str | None = None, verify: bool = True):
        self.folder = Path(folder)
        self.manifest = read_manifest(self.folder, kind=kind)
        self.kind = self.manifest["kind"]
        self.entries = sorted(self.manifest["shards"], key=lambda e: e["index"])
        self.rows = np.asarray([int(e["rows"]) for e in self.entries], np.int64)
        self.offsets = np.r_[0, np.cumsum(self.rows)]
        self.row_keys = tuple(self.entries[0]["row_keys"]) if self.entries else ()
        self.verify = verify
        self._verified: set[int] = set()

    def __len__(self) -> int:
        return int(self.offsets[-1])

    @property
    def config(self) -> dict[str, Any]:
        return self.manifest["config"]

    def read(self, j: int, keys: Sequence[str] | None = None) -> dict[str, np.ndarray]:
        """Arrays of the ``j``-th shard (all, or ``keys``)."""
        e = self.entries[j]
        sha = e["sha256"] if self.verify and j not in self._verified else None
        out = read_shard(self.folder / e["file"], kind=self.kind, cfg_hash=self.manifest["config_hash"],
                         keys=keys, sha256=sha)
        self._verified.add(j)
        return out

    def _check_keys(self, keys: Sequence[str]) -> list[str]:
        keys = list(keys)
        bad = [k for k in keys if k not in self.row_keys]
        if bad or not keys:
            raise ValueError(f"keys must be row arrays of {self.folder} ({list(self.row_keys)}), got {keys}")
        return keys

    def column(self, key: str) -> np.ndarray:
        """One row array over the whole set, (N, ...) (reads only that member of each shard)."""
        self._check_keys([key])
        return np.concatenate([self.read(j, [key])[key] for j in range(len(self.entries))])

    def load(self, keys: Sequence[str] | None = None) -> dict[str, np.ndarray]:
        """The row arrays (all, or ``keys``) of every shard, concatenated (for sets that fit in memory)."""
        keys = self._check_keys(self.row_keys if keys is None else keys)
        parts = [self.read(j, keys) for j in range(len(self.entries))]
        return {k: np.concatenate([p[k] for p in parts]) for k in keys}

    def split(self, group_key: str, fractions: Sequence[float], seed: int) -> np.ndarray:
        """(N,) :func:`group_split` labels by the row array ``group_key`` (e.g. "scene_index")."""
        return group_split(self.column(group_key), fractions, seed)

    def count(self, mask: Any = None) -> int:
        """Rows a stream with this mask yields in all (before dropping a last partial batch)."""
        return len(self) if mask is None else int(self._mask(mask).sum())

    def _mask(self, mask: Any) -> np.ndarray:
        m = np.asarray(mask)
        if m.dtype != bool or m.shape != (len(self),):
            raise ValueError(f"mask must be a ({len(self)},) bool array over the dataset's rows, "
                             f"got {m.dtype} {m.shape}")
        return m

    def stream(self, keys: Sequence[str], batch_size: int, *, seed: int | None = None, mask: Any = None,
               drop_last: bool = True, shards_in_memory: int = 1) -> Iterator[dict[str, np.ndarray]]:
        """Batches of the row arrays ``keys``, one shard (or a few) in memory at a time.

        Args:
          keys: row arrays to read.
          batch_size: rows per batch.
          seed: shuffles the shard order and the rows in memory (None: file order). Use
            ``seed + epoch`` for a different, reproducible order every epoch.
          mask: (N,) bool over the dataset's rows (global order = shard order); only True rows.
          drop_last: drop a last batch shorter than ``batch_size``.
          shards_in_memory: shards mixed together before batching (more = better shuffling).

        Yields:
          dict key -> (batch_size, ...) arrays.
        """
        keys = self._check_keys(keys)
        if not (isinstance(batch_size, (int, np.integer)) and batch_size >= 1):
            raise ValueError(f"batch_size must be a positive int, got {batch_size!r}")
        if not (isinstance(shards_in_memory, (int, np.integer)) and shards_in_memory >= 1):
            raise ValueError(f"shards_in_memory must be a positive int, got {shards_in_memory!r}")
        m = None if mask is None else self._mask(mask)
        rng = None if seed is None else np.random.default_rng([int(seed), 104729])
        order = np.arange(len(self.entries)) if rng is None else rng.permutation(len(self.entries))
        carry: dict[str, np.ndarray] | None = None
        for g in range(0, len(order), shards_in_memory):
            parts = [] if carry is None else [carry]
            for j in order[g:g + shards_in_memory]:
                sel = None if m is None else m[self.offsets[j]:self.offsets[j + 1]]
                if sel is not None and not sel.any():
                    continue
                arrays = self.read(int(j), keys)
                parts.append(arrays if sel is None else {k: v[sel] for k, v in arrays.items()})
            if not parts:
                continue
            pool = {k: np.concatenate([p[k] for p in parts]) for k in keys}
            n = len(pool[keys[0]])
            if rng is not None:
                perm = rng.permutation(n)
                pool = {k: v[perm] for k, v in pool.items()}
            full = n - n % batch_size
            for s in range(0, full, batch_size):
                yield {k: v[s:s + batch_size] for k, v in pool.items()}
            carry = {k: v[full:] for k, v in pool.items()} if full < n else None
        if carry is not None and not drop_last:
            yield carry

"""Tests of jaxclutter.utils.shards: writing, manifest, resume, refusal of bad shards, streaming, splits."""

import functools
import hashlib
import json
import os

import numpy as np
import pytest

from jaxclutter.utils import shards

KIND = "test.shards/1"
CONFIG = {"n": 10, "seed": 3}


def _make(i, rows_per_shard=10):
    """Shard i: rows with a global id, a scene id (2 scenes per shard) and an image-like array."""
    ids = np.arange(i * rows_per_shard, (i + 1) * rows_per_shard)
    return shards.ShardContent(
        rows={"id": ids, "scene": ids // 5, "img": np.broadcast_to(ids[:, None, None], (len(ids), 2, 3)).astype(np.float32)},
        extras={"table": np.array([i, i + 1]), "names": np.asarray(json.dumps(["a", "b"]))},
        meta={"seed": 3}, stats={"positives": int((ids % 2).sum()), "by": {"even": int((ids % 2 == 0).sum())}})


def _build(folder, n_shards=4, **kw):
    w = shards.ShardWriter(folder, KIND, CONFIG, n_shards=n_shards, info={"units": "none"}, **kw)
    return shards.fill(w, _make)


def test_write_manifest_and_read_back(tmp_path):
    man = _build(tmp_path)
    on_disk = json.loads((tmp_path / "manifest.json").read_text())
    assert on_disk == json.loads(json.dumps(man))
    assert man["complete"] and man["n_shards"] == 4 and man["shards_done"] == 4 and man["units"] == "none"
    assert man["config"] == CONFIG and man["config_hash"] == shards.config_hash(CONFIG)
    assert man["counts"] == {"rows": 40, "positives": 20, "by": {"even": 20}}
    for e in man["shards"]:
        p = tmp_path / e["file"]
        assert e["sha256"] == hashlib.sha256(p.read_bytes()).hexdigest() and e["rows"] == 10
        assert e["row_keys"] == ["id", "img", "scene"]
    arrays = shards.read_shard(tmp_path / "shard_00002.npz", kind=KIND, cfg_hash=man["config_hash"])
    np.testing.assert_array_equal(arrays["id"], np.arange(20, 30))
    np.testing.assert_array_equal(arrays["table"], [2, 3])
    meta = json.loads(str(arrays["meta"]))
    assert meta["shard"] == 2 and meta["rows"] == 10 and meta["seed"] == 3 and meta["kind"] == KIND
    r = shards.ShardReader(tmp_path, kind=KIND)
    assert len(r) == 40
    np.testing.assert_array_equal(r.column("id"), np.arange(40))
    full = r.load(["id", "img"])
    np.testing.assert_array_equal(full["img"][:, 1, 2], np.arange(40))


def test_resume_keeps_finished_shards_and_adopts_unlisted_ones(tmp_path):
    man = _build(tmp_path)
    p1, p3 = tmp_path / "shard_00001.npz", tmp_path / "shard_00003.npz"
    mtime1, sha3 = os.stat(p1).st_mtime_ns, man["shards"][3]["sha256"]
    p3.unlink()  # lost: made again, identically
    # A run stopped after writing shard 2 but before its manifest entry: the manifest lacks it.
    on_disk = json.loads((tmp_path / "manifest.json").read_text())
    on_disk["shards"] = [e for e in on_disk["shards"] if e["index"] != 2]
    (tmp_path / "manifest.json").write_text(json.dumps(on_disk))
    made = []
    w = shards.ShardWriter(tmp_path, KIND, CONFIG, n_shards=4, info={"units": "none"})
    assert sorted(w.done) == [0, 1, 2]  # shard 2 adopted after its meta was verified
    seen = []
    man2 = shards.fill(w, lambda i: made.append(i) or _make(i), progress=lambda *a: seen.append(a), stage="rebuild")
    assert made == [3] and os.stat(p1).st_mtime_ns == mtime1
    assert seen == [("rebuild", 3, 4), ("rebuild", 4, 4)]  # Progress(stage, shards done, n_shards): resumed at 3
    assert man2["shards"][3]["sha256"] == sha3
    assert man2["counts"] == man["counts"]  # the adopted shard's stats came from its meta


def test_corrupt_and_foreign_shards_are_refused(tmp_path):
    _build(tmp_path)
    p0 = tmp_path / "shard_00000.npz"
    good = p0.read_bytes()
    p0.write_bytes(good[:-50] + b"x" * 50)
    with pytest.raises(ValueError, match=r"shard_00000.npz does not match its sha256"):
        shards.ShardWriter(tmp_path, KIND, CONFIG, n_shards=4)
    with pytest.raises(ValueError, match=r"shard_00000.npz does not match its sha256"):
        next(shards.ShardReader(tmp_path).stream(["id"], 4))
    with pytest.raises(ValueError, match=r"shard_00000.npz is corrupt"):
        shards.read_shard(p0)
    p0.write_bytes(good)
    with pytest.raises(ValueError, match="another config"):
        shards.ShardWriter(tmp_path, KIND, {**CONFIG, "seed": 4}, n_shards=4)
    with pytest.raises(ValueError, match="another config"):
        shards.ShardWriter(tmp_path, "other.kind/1", CONFIG, n_shards=4)
    # A stray shard of another config in a fresh folder (no manifest) names the file.
    other = tmp_path / "other"
    other.mkdir()
    (other / "shard_00000.npz").write_bytes(good)
    with pytest.raises(ValueError, match=r"shard_00000.npz was made with config"):
        shards.ShardWriter(other, KIND, {"n": 1}, n_shards=1)
    (tmp_path / "manifest.json").write_text("{not json")
    with pytest.raises(ValueError, match="manifest .*manifest.json is corrupt"):
        shards.ShardReader(tmp_path)
    with pytest.raises(FileNotFoundError, match="no manifest.json"):
        shards.ShardReader(tmp_path / "nothing")


def test_incomplete_dataset_is_refused_by_the_reader(tmp_path):
    w = shards.ShardWriter(tmp_path, KIND, CONFIG, n_shards=3)
    w.write(0, _make(0))
    with pytest.raises(ValueError, match="incomplete"):
        shards.ShardReader(tmp_path)
    with pytest.raises(ValueError, match=r"shards \[1, 2\] missing"):
        w.finish()
    with pytest.raises(ValueError, match=r"shard index must be in \[0, 3\)"):
        w.write(3, _make(3))
    # Open-ended writer: the number of shards is fixed when it finishes.
    w2 = shards.ShardWriter(tmp_path / "open", KIND, CONFIG)
    for i in range(2):
        w2.write(i, _make(i))
    assert w2.finish()["n_shards"] == 2 and len(shards.ShardReader(tmp_path / "open")) == 20


def test_stream_is_seeded_complete_and_masked(tmp_path):
    _build(tmp_path, n_shards=5)
    r = shards.ShardReader(tmp_path)
    batches = list(r.stream(["id", "img"], 8, seed=1))
    assert len(batches) == 50 // 8 and all(len(b["id"]) == 8 for b in batches)
    ids = np.concatenate([b["id"] for b in batches])
    assert len(np.unique(ids)) == len(ids) == 48  # no repeats; 2 rows dropped (partial batch)
    for b in batches:  # keys stay aligned row by row
        np.testing.assert_array_equal(b["img"][:, 0, 0], b["id"])
    again = np.concatenate([b["id"] for b in r.stream(["id"], 8, seed=1)])
    np.testing.assert_array_equal(again, ids)  # same seed, same order
    other = np.concatenate([b["id"] for b in r.stream(["id"], 8, seed=2)])
    assert not np.array_equal(other, ids)
    assert not np.array_equal(ids, np.sort(ids))  # shuffled
    plain = np.concatenate([b["id"] for b in r.stream(["id"], 8, drop_last=False)])
    np.testing.assert_array_equal(plain, np.arange(50))  # no seed: file order, nothing dropped
    mask = (np.arange(50) % 3) == 0
    sel = np.concatenate([b["id"] for b in r.stream(["id"], 4, seed=0, mask=mask, drop_last=False)])
    np.testing.assert_array_equal(np.sort(sel), np.arange(50)[mask])
    assert r.count(mask) == mask.sum()
    mixed = np.concatenate([b["id"] for b in r.stream(["id"], 5, seed=0, shards_in_memory=2)])
    assert sorted(mixed.tolist()) == list(range(50))
    with pytest.raises(ValueError, match="row arrays"):
        next(r.stream(["table"], 4))
    with pytest.raises(ValueError, match="mask must be"):
        next(r.stream(["id"], 4, mask=np.ones(3, bool)))


def test_stream_reads_one_shard_at_a_time(tmp_path, monkeypatch):
    _build(tmp_path, n_shards=4)
    r = shards.ShardReader(tmp_path)
    seen = []
    original = r.read

    def spy(j, keys=None):
        seen.append((j, tuple(keys)))
        return original(j, keys)

    monkeypatch.setattr(r, "read", spy)
    it = r.stream(["id"], 5, seed=3)
    next(it)
    assert len(seen) == 1 and seen[0][1] == ("id",)  # one shard, one key, before the first batch
    list(it)
    assert sorted(j for j, _ in seen) == [0, 1, 2, 3]


def test_group_split_keeps_groups_whole():
    rng = np.random.default_rng(0)
    groups = np.repeat(np.arange(60), rng.integers(1, 20, 60))  # 60 scenes of unequal size
    split = shards.group_split(groups, (0.8, 0.1, 0.1), seed=5)
    assert split.dtype == np.int8 and split.shape == groups.shape
    for g in np.unique(groups):
        assert len(np.unique(split[groups == g])) == 1  # a scene never straddles two splits
    frac = np.bincount(split, minlength=3) / len(groups)
    assert np.all(np.abs(frac - [0.8, 0.1, 0.1]) <= 20 / len(groups))  # within one group's size
    np.testing.assert_array_equal(shards.group_split(groups, (0.8, 0.1, 0.1), seed=5), split)
    assert not np.array_equal(shards.group_split(groups, (0.8, 0.1, 0.1), seed=6), split)
    with pytest.raises(ValueError, match="fractions"):
        shards.group_split(groups, (0.8, 0.3), seed=0)


def test_reader_split_by_scene(tmp_path):
    _build(tmp_path, n_shards=4)
    r = shards.ShardReader(tmp_path)
    split = r.split("scene", (0.5, 0.25, 0.25), seed=0)
    scene = r.column("scene")
    train_ids = np.concatenate([b["id"] for b in r.stream(["id"], 5, seed=0, mask=split == 0)])
    test_ids = np.concatenate([b["id"] for b in r.stream(["id"], 5, seed=0, mask=split == 2)])
    assert not set(scene[train_ids]) & set(scene[test_ids])


@pytest.mark.slow
def test_parallel_fill_matches_serial(tmp_path):
    a = _build(tmp_path / "a", n_shards=3)
    w = shards.ShardWriter(tmp_path / "b", KIND, CONFIG, n_shards=3, info={"units": "none"})
    b = shards.fill(w, functools.partial(_make, rows_per_shard=10), workers=2)
    assert [e["sha256"] for e in a["shards"]] == [e["sha256"] for e in b["shards"]]

"""Benchmark of collision-dataset generation (thesis ch. 4.3).

Parts (each writes into the results JSON, ``--out``; timing: ``jaxclutter.utils.bench``):
  cpu:    end-to-end generation (MuJoCo settling, embree depth, FCL labels, NPZ shards) with a process
          pool over shards, ``--samples`` samples, extrapolated to 60,000; plus a per-stage breakdown
          on one scene and the class balance.
  jax:    JAX ray casting (render.render_depth_jax, vmapped over pixels and poses) of full 640x480
          scene images and of 156x156 gripper crops, compile time apart from steady state (median of
          3), and its depth against embree on the same scene (max |dz| where both hit).

  python experiments/bench_collision_data.py --samples 6000 --workers 2 --out results/collision/data_generation_cpu_6k.json
  PYTHONPATH=. python3 experiments/bench_collision_data.py --parts cpu --samples 60000 --workers 16 --out $OUT/col.json
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

from jaxclutter.utils.bench import compile_time, jax_time, result_path, throughput, timed
from jaxclutter.utils.report import write_metrics


def bench_stages(seed: int = 0) -> dict:
    from jaxclutter.collision import Camera, CATEGORIES, SampleConfig, SceneContext, make_gripper, make_sample, \
        make_bin_scene, sample_pose
    from jaxclutter.collision.scene import TRAIN_FAMILIES

    rng = np.random.default_rng(seed)
    cam, g = Camera.d455(), make_gripper()
    scene, t_settle = timed(make_bin_scene, rng, TRAIN_FAMILIES, n_objects=30)
    ctx, t_ctx = timed(SceneContext, scene, cam, g)
    cfg = SampleConfig()
    tp = ts = 0.0
    n = 200
    for i in range(n):  # each stage once per pose (the rng stream makes every call different)
        (T, uv), dp = timed(sample_pose, ctx, rng, CATEGORIES[i % 4], cfg)
        _, dsamp = timed(make_sample, ctx, T, rng, cfg, uv)
        tp += dp
        ts += dsamp
    return {"settle_30_objects_s": t_settle, "scene_context_s (I_s 640x480 + BVHs)": t_ctx,
            "scene_faces": int(sum(len(m.faces) for m in scene.meshes)),
            "pose_sampling_ms": 1e3 * tp / n, "sample_ms (I_g crop, compose, clouds, label)": 1e3 * ts / n}


def bench_cpu(samples: int, workers: int, seed: int = 0) -> dict:
    from jaxclutter.collision.dataset import GenerationConfig, generate

    cfg = GenerationConfig(samples=samples, seed=seed)
    tmp = Path(tempfile.mkdtemp(prefix="bench_collision_"))
    try:
        import resource

        def cpu_s():
            r = [resource.getrusage(w) for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)]
            return sum(x.ru_utime + x.ru_stime for x in r)

        load0 = os.getloadavg()[0]
        c0 = cpu_s()
        man, dt = timed(generate, cfg, tmp, workers=workers)
        core_s = cpu_s() - c0  # pool workers are joined, so their CPU time is counted
        size = sum(p.stat().st_size for p in tmp.iterdir())
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    c = man["counts"]
    rate = throughput(c["samples"], dt)
    per = core_s / c["samples"]
    return {"samples": c["samples"], "workers": workers, "seconds": dt, "samples_per_s": rate,
            "core_seconds_per_sample": per, "load_avg_1min_before": load0, "load_avg_1min_after": os.getloadavg()[0],
            "idle_cores_estimate_samples_per_s": workers / per, "idle_cores_estimate_60k_s": 60_000 * per / workers,
            "extrapolated_60k_s": 60_000 / rate, "colliding_fraction": man["class_balance"]["colliding_fraction"],
            "fingertip_only_fraction": c["fingertip_only"] / c["samples"], "bytes_per_sample": size / c["samples"],
            "config": man["config"]}


def bench_jax(batch: int = 256, seed: int = 0, full_image: bool = True) -> dict:
    """JAX renderer vs embree on one 30-object scene (full image, unless ``full_image`` is False)
    and a batch of gripper crops."""
    import jax
    import jax.numpy as jnp

    from jaxclutter.collision import CATEGORIES, Camera, MeshRaycaster, SampleConfig, SceneContext, make_gripper, \
        make_bin_scene, pixel_rays, sample_pose
    from jaxclutter.collision.render import render_depth_jax, transform_triangles
    from jaxclutter.collision.scene import TRAIN_FAMILIES

    rng = np.random.default_rng(seed)
    cam, g = Camera.d455(), make_gripper()
    ctx = SceneContext(make_bin_scene(rng, TRAIN_FAMILIES, n_objects=30), cam, g)
    mesh = ctx.scene.combined()
    tris = jnp.asarray(transform_triangles(ctx.T_c_w, mesh.triangles), jnp.float32)
    dirs = jnp.asarray(pixel_rays(cam), jnp.float32)
    out = {"device": jax.devices()[0].device_kind, "scene_faces": int(len(mesh.faces))}
    if full_image:
        out.update(_bench_full_image(ctx, mesh, tris, dirs))
    return _bench_crops(out, ctx, cam, g, rng, batch)


def _bench_full_image(ctx, mesh, tris, dirs) -> dict:
    import jax
    import jax.numpy as jnp

    from jaxclutter.collision import pixel_rays
    from jaxclutter.collision.render import render_depth_jax, transform_triangles

    cam = ctx.cam
    full_c, compile_full = compile_time(render_depth_jax, tris, dirs)
    z = np.asarray(jax.block_until_ready(full_c(tris, dirs)))
    t_full = jax_time(full_c, tris, dirs, repeats=3, min_sample_s=0.0)
    z_ref = ctx.z_scene.ravel()
    both = (z > 0) & (z_ref > 0)
    out = {"full_image_s": t_full, "full_image_compile_s": compile_full,
           "full_vs_embree_max_abs_dz_m": float(np.abs(z - z_ref)[both].max()),
           "full_pixels_over_1e-5m": int((np.abs(z - z_ref)[both] > 1e-5).sum()),
           "full_hit_mask_agreement": float(np.mean((z > 0) == (z_ref > 0)))}
    # float64 (the renderer follows the input dtype)
    jax.config.update("jax_enable_x64", True)
    tris64 = jnp.asarray(transform_triangles(ctx.T_c_w, mesh.triangles), jnp.float64)
    dirs64 = jnp.asarray(pixel_rays(cam), jnp.float64)
    full64, _ = compile_time(render_depth_jax, tris64, dirs64)
    z64 = np.asarray(jax.block_until_ready(full64(tris64, dirs64)))
    both64 = (z64 > 0) & (z_ref > 0)
    out.update({"full_image_f64_s": jax_time(full64, tris64, dirs64, repeats=3, min_sample_s=0.0),
                "full_f64_vs_embree_max_abs_dz_m": float(np.abs(z64 - z_ref)[both64].max()),
                "full_f64_hit_mask_agreement": float(np.mean((z64 > 0) == (z_ref > 0)))})
    jax.config.update("jax_enable_x64", False)
    return out


def _bench_crops(out, ctx, cam, g, rng, batch) -> dict:
    import jax
    import jax.numpy as jnp

    from jaxclutter.collision import CATEGORIES, MeshRaycaster, SampleConfig, pixel_rays, sample_pose
    from jaxclutter.collision.render import render_depth_jax, transform_triangles

    # gripper crops: vmap over poses (and pixels inside render_depth_jax)
    cfg = SampleConfig()
    poses, uvs = [], []
    for i in range(batch):
        T, uv = sample_pose(ctx, rng, CATEGORIES[i % 4], cfg)
        poses.append(ctx.T_c_w @ T)
        uvs.append(uv)
    T_c_g = jnp.asarray(np.stack(poses), jnp.float32)
    uv = jnp.asarray(np.asarray(uvs), jnp.float32)
    gtris = jnp.asarray(g.mesh.triangles, jnp.float32)
    c = cfg.crop
    vv, uu = jnp.meshgrid(jnp.arange(c, dtype=jnp.float32), jnp.arange(c, dtype=jnp.float32), indexing="ij")

    def crop_depth(T, uv0):
        d = jnp.stack([(uu.ravel() + uv0[0] - cam.cx) / cam.fx, (vv.ravel() + uv0[1] - cam.cy) / cam.fy,
                       jnp.ones(c * c, jnp.float32)], axis=1)
        return render_depth_jax(transform_triangles(T, gtris), d, chunk=128)

    crops_c, out["crop_compile_s"] = compile_time(jax.vmap(crop_depth), T_c_g, uv)
    zc = np.asarray(jax.block_until_ready(crops_c(T_c_g, uv)))
    t_crop = jax_time(crops_c, T_c_g, uv, repeats=3, min_sample_s=0.0)
    caster = MeshRaycaster(g.mesh)
    diffs, agree = [], []
    for k in range(8):
        ref = caster.depth(poses[k], pixel_rays(cam, uvs[k][0], uvs[k][1], c, c))
        b = (ref > 0) & (zc[k] > 0)
        diffs.append(np.abs(ref - zc[k])[b].max())
        agree.append(np.mean((ref > 0) == (zc[k] > 0)))
    out.update({"crop_batch": batch, "crop_batch_s": t_crop, "crops_per_s": batch / t_crop,
                "crop_vs_embree_max_abs_dz_m": float(max(diffs)), "crop_hit_mask_agreement": float(min(agree)),
                "gripper_faces": g.n_faces})
    # embree on the same work in this process, for the ratio
    def embree_batch():
        for k in range(batch):
            caster.depth(poses[k], pixel_rays(cam, uvs[k][0], uvs[k][1], c, c))

    _, t_embree = timed(embree_batch)
    out["embree_crops_per_s_1core"] = throughput(batch, t_embree)
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--samples", type=int, default=3000)
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    p.add_argument("--parts", default="stages,cpu", help="comma list of stages,cpu,jax")
    p.add_argument("--jax-batch", type=int, default=256, help="gripper crops per JAX batch")
    p.add_argument("--skip-full", action="store_true",
                   help="jax part: gripper crops only (the full 640x480 image compiled for over 9 min on an H100)")
    p.add_argument("--out", default="runs/bench", help="results JSON (a folder: <folder>/bench_collision_data.json)")
    args = p.parse_args(argv)
    res = {"command": " ".join(sys.argv), "parts": args.parts}
    path = result_path(args.out, "bench_collision_data")
    parts = args.parts.split(",")
    if "jax" in parts:
        res["jax"] = bench_jax(args.jax_batch, full_image=not args.skip_full)
        print("jax", json.dumps(res["jax"], indent=1), flush=True)
        write_metrics(path, res)
    if "stages" in parts:
        res["stages"] = bench_stages()
        print("stages", json.dumps(res["stages"], indent=1), flush=True)
        write_metrics(path, res)
    if "cpu" in parts:
        os.environ["JAX_PLATFORMS"] = "cpu"  # pool workers (spawned) never touch the GPU
        res["cpu"] = bench_cpu(args.samples, args.workers)
        print("cpu", json.dumps({k: v for k, v in res["cpu"].items() if k != "config"}, indent=1), flush=True)
        write_metrics(path, res)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()

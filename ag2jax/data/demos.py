"""The embedded demonstration dataset: a capsule hand (not the robot, not the proxy) doing the
tasks' manipulations in procedurally varied scenes, rendered with our MJX ray renderer.

Per clip (``T`` frames, time fraction u = t/(T-1), timing (u_r, u_g, u_m), smoothstep S):

    object:  q(u) = q0 + S((u - u_g)/(u_m - u_g)) (q1 - q0)                  (kinematic)
    grip:    p(u) = handle(q0) - 0.35 a + S(u/u_r) 0.35 a        for u < u_r  (reach along a)
                  = handle(q(u))                                  for u_r <= u <= u_m
                  = handle(q1) - 0.25 S((u - u_m)/(1 - u_m)) a    after      (release)
    curl:    open 0.15 -> closed (wrap 1.1 / poke 0.25) during [u_r, u_g], open again after u_m
    hand:    R(u) = hand_rotation(R_obj(u) R_obj(0)^T a, R_obj(u) k),  wrist = p - R g_H

where ``handle(q)`` is the mean attach point of the task (`compile_task`) in world coordinates,
``a`` the sampled pointing direction and ``k`` the handle's long axis. Frames come from
`RayRenderer.render_pose` (jittered camera); per-clip colours and lighting are traced inputs
(effective ambient A and diffuse D: albedo x A/a0, light x D/((1-a0) A/a0), a0 = renderer
ambient), so one compile per family serves every clip. Masks = pixels whose geom id is an
avatar geom. Layout written by :func:`make_demos` (read by ``python -m ag2jax preprocess``)::

    OUT/videos/<clip_id>/00000.png ...   RGB frames with the hand visible (agent-aware copy)
    OUT/masks/<clip_id>/00000.png ...    0/255 agent masks, same names
    OUT/demos.json                       profile + every clip's sampled parameters
"""

from __future__ import annotations

import dataclasses
import json
import os
import pathlib
import shutil
import time
from collections.abc import Callable
from typing import Any

import cv2
import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from ag2jax.checks import is_positive_int
from ag2jax.render.raycast import RayRenderer, RenderConfig
from ag2jax.tasks import registry
from ag2jax.tasks.model import build_spec, compile_task
from ag2jax.data import avatar as A
from ag2jax.data import demo_scenes as S


@dataclasses.dataclass(frozen=True)
class DemoProfile:
    """Dataset size and the pretraining run that goes with it."""

    clips: int
    frames: int
    resolution: int
    encoder_depth: int
    pretrain_resolution: int
    pretrain_steps: int
    batch_clips: int
    embed_dim: int
    dtype: str


# 'gpu': measured on one H100 (benchmarks/results/README.md): make-demos 86 s (6 workers),
#        6000 ResNet50 updates in 106 s (3,625 clips/s); that encoder's reward trains
#        pull_drawer to success in 2 min and gives the Table II numbers there.
# 'cpu': a smoke-test encoder only (minutes on 2 cores), not useful for real rewards.
PROFILES: dict[str, DemoProfile] = {
    "gpu": DemoProfile(
        clips=360,
        frames=48,
        resolution=128,
        encoder_depth=50,
        pretrain_resolution=128,
        pretrain_steps=6000,
        batch_clips=64,
        embed_dim=1024,
        dtype="bfloat16",
    ),
    "cpu": DemoProfile(
        clips=24,
        frames=20,
        resolution=64,
        encoder_depth=18,
        pretrain_resolution=32,
        pretrain_steps=150,
        batch_clips=8,
        embed_dim=128,
        dtype="float32",
    ),
}
BASE_AMBIENT = 0.35
MANIFEST = "demos.json"


def get_profile(name: str, **overrides) -> DemoProfile:
    if name not in PROFILES:
        raise ValueError(f"unknown profile {name!r}; valid: {', '.join(PROFILES)}")
    return dataclasses.replace(
        PROFILES[name], **{k: v for k, v in overrides.items() if v is not None}
    )


@dataclasses.dataclass
class SceneVariant:
    """One compiled demo scene: model, mjx model, static indices."""

    m: mujoco.MjModel
    mx: Any
    object_body: int
    object_qadr: int
    kind: str
    attach_local: np.ndarray
    handle_axis: np.ndarray  # long axis of the handle geom in the object frame
    avatar_qadr: np.ndarray  # qpos index of each avatar hinge
    avatar_geoms: np.ndarray
    grip_local: np.ndarray
    qpos0: np.ndarray


def build_variant(sample: S.DemoSample) -> SceneVariant:
    """Compiles the task scene with ``sample.params`` plus the avatar."""
    task = registry.get(sample.task)
    spec = build_spec(task, params=sample.params)
    geo = A.AvatarGeometry(scale=sample.hand_scale)
    joints = A.add_avatar(spec, geo)
    # one model name per family: twin tasks (open/close, ...) then share one pytree structure
    # (MJX keeps the names blob as static data), hence one compiled clip renderer
    spec.modelname = f"demo_{sample.family}"
    m = spec.compile()
    # attach points of the object alone; the demo's own start/goal (inside the variant's range)
    _, tm = compile_task(
        dataclasses.replace(task, init=sample.q_start, goal=sample.q_end), params=sample.params
    )
    hid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, task.attach[0].geom)
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, m.geom_quat[hid])
    axis = rot.reshape(3, 3)[:, int(np.argmax(m.geom_size[hid]))]
    if task.kind == "free":
        axis = np.array([1.0, 0.0, 0.0])
    qadr = np.array(
        [m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in joints]
    )
    qpos0 = m.qpos0.copy()
    qpos0[: tm.qpos0.size] = tm.qpos0  # the avatar's joints come last in qpos
    return SceneVariant(
        m,
        mjx.put_model(m, impl="jax"),
        tm.object_body,
        tm.object_qadr,
        task.kind,
        tm.attach_local,
        axis,
        qadr,
        A.avatar_geom_ids(m),
        geo.grip_point(S.GRIP_STYLE[sample.family]),
        qpos0,
    )


def _same_structure(mx, template):
    """``mx`` with the hfield broad-phase bound (collision only) taken from ``template``, so
    models that differ only in sizes share one pytree structure (and one compile)."""
    impl = dataclasses.replace(mx._impl, geom_rbound_hfield=template._impl.geom_rbound_hfield)
    return dataclasses.replace(mx, _impl=impl)


def _smooth(x):
    x = jnp.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def clip_inputs(v: SceneVariant, s: S.DemoSample, frames: int) -> dict[str, np.ndarray]:
    """The traced per-clip inputs (arrays only) of the renderer function."""
    albedo = np.zeros((v.m.ngeom, 3), np.float32)
    for g in range(v.m.ngeom):
        mid = v.m.geom_matid[g]
        name = mujoco.mj_id2name(v.m, mujoco.mjtObj.mjOBJ_MATERIAL, mid) if mid >= 0 else None
        albedo[g] = s.colors.get(name, v.m.geom_rgba[g, :3]) if name else v.m.geom_rgba[g, :3]
    c = s.ambient / BASE_AMBIENT
    k = s.diffuse / ((1 - BASE_AMBIENT) * c)
    u = np.linspace(0.0, 1.0, frames)
    rng = np.random.default_rng(s.seed)
    phase = rng.uniform(0, 2 * np.pi, (3,))
    tremor = s.tremor * np.sin(2 * np.pi * 1.7 * u[:, None] * 3 + phase[None])
    f = np.float32
    return dict(
        albedo=(albedo * c).astype(f),
        gsize=v.m.geom_size.astype(f),
        light=(np.asarray(s.light_dir) * k).astype(f),
        cam_pos=np.asarray(s.cam_pos, f),
        cam_lookat=np.asarray(s.cam_lookat, f),
        fovy=np.asarray(s.fovy, f),
        q_start=np.asarray(s.q_start, f),
        q_end=np.asarray(s.q_end, f),
        approach=np.asarray(s.approach, f),
        timing=np.asarray(s.timing, f),
        tremor=tremor.astype(f),
        attach_local=v.attach_local.mean(0).astype(f),
        handle_axis=v.handle_axis.astype(f),
        grip_local=v.grip_local.astype(f),
        qpos0=v.qpos0.astype(f),
        u=u.astype(f),
        curl_closed=np.asarray(1.1 if S.GRIP_STYLE[s.family] == "wrap" else 0.25, f),
    )


def make_clip_fn(v: SceneVariant, height: int, width: int, frame_batch: int = 8) -> Callable:
    """jit(fn(mx, inputs) -> (rgb uint8 [T,H,W,3], mask bool [T,H,W])) for ``v``'s family."""
    base = RayRenderer(v.m, v.mx, RenderConfig(height=height, width=width, ambient=BASE_AMBIENT))
    ob, oq, free = v.object_body, v.object_qadr, v.kind == "free"
    aq = jnp.asarray(v.avatar_qadr)
    av_ids = jnp.asarray(v.avatar_geoms)
    mocap_id = int(
        v.m.body_mocapid[mujoco.mj_name2id(v.m, mujoco.mjtObj.mjOBJ_BODY, A.AVATAR_BODY)]
    )

    def fn(mx, x):
        r = base.with_arrays(mx=mx, albedo=x["albedo"], geom_size=x["gsize"], light=x["light"])
        u = x["u"]
        t_r, t_g, t_m = x["timing"][0], x["timing"][1], x["timing"][2]
        s_obj = _smooth((u - t_g) / (t_m - t_g))
        q = x["q_start"][None] + s_obj[:, None] * (x["q_end"] - x["q_start"])[None]
        qpos = jnp.broadcast_to(x["qpos0"], (u.shape[0], x["qpos0"].shape[0]))
        n = 3 if free else 1
        qpos = qpos.at[:, oq : oq + n].set(q)
        d0 = mjx.make_data(mx, impl="jax")
        kin = jax.vmap(lambda qp: mjx.kinematics(mx, d0.replace(qpos=qp)))(qpos)
        xmat, xpos = kin.xmat[:, ob], kin.xpos[:, ob]
        handle = xpos + jnp.einsum("tij,j->ti", xmat, x["attach_local"])
        rel = jnp.einsum("tij,kj->tik", xmat, xmat[0])  # R_obj(u) R_obj(0)^T
        a = jnp.einsum("tij,j->ti", rel, x["approach"])
        knuckle = jnp.einsum("tij,j->ti", xmat, x["handle_axis"])
        R = A.hand_rotation(a, knuckle)
        reach = _smooth(u / t_r)[:, None]
        release = _smooth((u - t_m) / (1 - t_m))[:, None]
        grip = jnp.where((u < t_r)[:, None], handle[0] - 0.35 * (1 - reach) * a[0], handle)
        grip = jnp.where((u > t_m)[:, None], handle[-1] - 0.25 * release * a[-1], grip)
        grip = grip + x["tremor"]
        wrist = A.wrist_from_grip(grip, R, x["grip_local"])
        closing = _smooth((u - t_r) / (t_g - t_r)) * (1 - release[:, 0])
        curl = 0.15 + closing * (x["curl_closed"] - 0.15)
        qpos = qpos.at[:, aq].set(A.curl_qpos(curl, aq.shape[0]))

        def one(args):
            qp, w, rq = args
            d = d0.replace(
                qpos=qp,
                mocap_pos=d0.mocap_pos.at[mocap_id].set(w),
                mocap_quat=d0.mocap_quat.at[mocap_id].set(rq),
            )
            d = mjx.kinematics(mx, d)
            fr = r.render_pose(d, x["cam_pos"], x["cam_lookat"], x["fovy"])
            return fr.rgb, jnp.isin(fr.geom_id, av_ids)

        return jax.lax.map(one, (qpos, wrist, A.mat_to_quat(R)), batch_size=frame_batch)

    return jax.jit(fn)


def _write_png(path: pathlib.Path, img: np.ndarray) -> None:
    img = cv2.cvtColor(img, cv2.COLOR_RGB2BGR) if img.ndim == 3 else img
    if not cv2.imwrite(str(path), img):
        raise OSError(f"could not write {path}")


def _prepare_out(out: pathlib.Path, overwrite: bool) -> None:
    if out.exists() and any(out.iterdir()):
        if not overwrite:
            raise FileExistsError(f"{out} is not empty; pass --overwrite to replace a demo dataset")
        if not (out / MANIFEST).is_file():
            raise FileExistsError(
                f"{out} is not empty and holds no {MANIFEST}: refusing to delete "
                "non-demo content; choose another --out"
            )
        for sub in ("videos", "masks"):
            shutil.rmtree(out / sub, ignore_errors=True)
        (out / MANIFEST).unlink()
    (out / "videos").mkdir(parents=True, exist_ok=True)
    (out / "masks").mkdir(parents=True, exist_ok=True)


def _jsonable(s: S.DemoSample) -> dict:
    d = dataclasses.asdict(s)
    d["params"] = dataclasses.asdict(s.params)
    return d


def sample_demos(num_clips: int, seed: int, families=S.FAMILIES) -> list[S.DemoSample]:
    """``num_clips`` samples cycling through ``families`` (balanced), deterministic in ``seed``."""
    bad = [f for f in families if f not in S.FAMILIES]
    if bad:
        raise ValueError(f"unknown families {bad}; valid: {', '.join(S.FAMILIES)}")
    rng = np.random.default_rng(seed)
    mats = {}
    out = []
    for i in range(num_clips):
        fam = families[i % len(families)]
        if fam not in mats:  # palette of this family's scene + avatar (names and base colours)
            spec = build_spec(S.family_tasks(fam)[0])
            A.add_avatar(spec)
            m = spec.compile()
            mats[fam] = {
                mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_MATERIAL, j): tuple(m.mat_rgba[j, :3])
                for j in range(m.nmat)
            }
        out.append(S.sample_demo(fam, rng, mats[fam], seed=int(rng.integers(2**31))))
    return out


def _render_clips(
    out: pathlib.Path,
    prof: DemoProfile,
    items: list[tuple[int, S.DemoSample]],
    log=None,
    total: int | None = None,
    t0: float | None = None,
) -> list[dict]:
    """Renders and writes the clips ``items`` ((index, sample) pairs); returns their records."""
    templates: dict[str, Any] = {}
    fns: dict[tuple[str, Any], Callable] = {}  # one compiled renderer per (family, model structure)
    records = []
    t0 = time.perf_counter() if t0 is None else t0
    for n, (i, s) in enumerate(items):
        v = build_variant(s)
        mx = _same_structure(v.mx, templates.setdefault(s.family, v.mx))
        key = (s.family, jax.tree.structure(mx))
        if key not in fns:
            fns[key] = make_clip_fn(v, prof.resolution, prof.resolution)
        rgb, mask = jax.device_get(fns[key](mx, clip_inputs(v, s, prof.frames)))
        cid = f"{i:04d}_{s.task}"
        for sub in ("videos", "masks"):
            (out / sub / cid).mkdir()
        for t in range(prof.frames):
            _write_png(out / "videos" / cid / f"{t:05d}.png", np.asarray(rgb[t]))
            _write_png(out / "masks" / cid / f"{t:05d}.png", np.asarray(mask[t], np.uint8) * 255)
        records.append({"id": cid, "mask_fraction": float(np.mean(mask)), **_jsonable(s)})
        if log and total and (n + 1) % max(1, total // 10) == 0:
            log(f"[make-demos] {n + 1}/{total} clips ({time.perf_counter() - t0:.0f}s)")
    return records


def make_demos(
    out: str | pathlib.Path,
    profile: str = "cpu",
    clips: int | None = None,
    frames: int | None = None,
    resolution: int | None = None,
    seed: int = 0,
    overwrite: bool = False,
    families=S.FAMILIES,
    log=print,
    workers: int = 1,
) -> dict:
    """Renders and writes the demo dataset (layout in the module docstring); returns the manifest.

    ``workers > 1`` renders the families in that many spawned processes (each compiles only its
    own families' renderers; the output is the same as with one worker, clip for clip).
    """
    prof = get_profile(profile, clips=clips, frames=frames, resolution=resolution)
    if prof.clips < 1 or prof.frames < 3 or prof.resolution < 8:
        raise ValueError(f"need clips >= 1, frames >= 3, resolution >= 8; got {prof}")
    if not is_positive_int(workers):
        raise ValueError(f"workers must be a positive int, got {workers!r}")
    out = pathlib.Path(out)
    _prepare_out(out, overwrite)
    t0 = time.perf_counter()
    samples = sample_demos(prof.clips, seed, families)
    items = list(enumerate(samples))
    groups: dict[str, list] = {}
    for it in items:
        groups.setdefault(it[1].family, []).append(it)
    if workers == 1 or len(groups) == 1:
        records = _render_clips(out, prof, items, log, prof.clips, t0)
    else:
        import concurrent.futures
        import multiprocessing

        # Balance by clip count: round-robin the families over min(workers, families) jobs.
        jobs: list[list] = [[] for _ in range(min(workers, len(groups)))]
        for k, g in enumerate(sorted(groups.values(), key=len, reverse=True)):
            jobs[k % len(jobs)].extend(g)
        records = []
        ctx = multiprocessing.get_context("spawn")
        # workers inherit the environment: no GPU memory preallocation, so they can share a GPU
        old_env = os.environ.get("XLA_PYTHON_CLIENT_PREALLOCATE")
        os.environ["XLA_PYTHON_CLIENT_PREALLOCATE"] = "false"
        try:
            pool = concurrent.futures.ProcessPoolExecutor(len(jobs), mp_context=ctx)
            futs = [
                pool.submit(_render_clips, out, prof, job) for job in jobs
            ]  # spawned: fresh JAX each
        finally:
            if old_env is None:
                os.environ.pop("XLA_PYTHON_CLIENT_PREALLOCATE", None)
            else:
                os.environ["XLA_PYTHON_CLIENT_PREALLOCATE"] = old_env
        with pool:
            for f in concurrent.futures.as_completed(futs):
                records.extend(f.result())
                if log:
                    log(
                        f"[make-demos] {len(records)}/{prof.clips} clips ({time.perf_counter() - t0:.0f}s)"
                    )
        records.sort(key=lambda r: r["id"])
    manifest = {
        "profile": profile,
        "config": dataclasses.asdict(prof),
        "seed": seed,
        "min_param_dist": S.MIN_PARAM_DIST,
        "min_camera_dist": S.MIN_CAMERA_DIST,
        "seconds": time.perf_counter() - t0,
        "clips": records,
    }
    (out / MANIFEST).write_text(json.dumps(manifest, indent=1) + "\n")
    if log:
        log(
            f"[make-demos] wrote {prof.clips} clips x {prof.frames} frames at {prof.resolution}px "
            f"to {out} in {manifest['seconds']:.0f}s"
        )
    return manifest


# ----------------------------------------------------------------------------- default encoder
def ag2jax_home() -> pathlib.Path:
    """Root of generated artifacts: ``$AG2JAX_HOME`` if set, else ``~/.cache/ag2jax``."""
    return pathlib.Path(os.environ.get("AG2JAX_HOME", pathlib.Path.home() / ".cache" / "ag2jax"))


# Encoders trained on the same demos (Table II's comparison): 'ours' (agent removed, TCN),
# 'agent_aware' (agent NOT removed, TCN: our analog of R3M), 'vip' (agent removed, VIP loss).
VARIANTS = ("ours", "agent_aware", "vip")


def _check_variant(variant: str) -> None:
    if variant not in VARIANTS:
        raise ValueError(f"unknown pretraining variant {variant!r}; valid: {', '.join(VARIANTS)}")


def default_paths(profile: str, variant: str = "ours") -> dict[str, pathlib.Path]:
    """Where the default chain lives: ``<home>/demos-<profile>`` (make-demos),
    ``<home>/pretrain-<profile>/agent_removed`` (preprocess), ``<home>/pretrain-<profile>``
    (pretrain run) and its final ``encoder`` directory.

    Other variants run in ``<home>/pretrain-<profile>-<variant>``; 'vip' reuses the agent-removed
    dataset of 'ours', 'agent_aware' keeps its own copy of the raw frames (``frames/``).
    """
    get_profile(profile)
    _check_variant(variant)
    home = ag2jax_home()
    base = home / f"pretrain-{profile}"
    run = base if variant == "ours" else home / f"pretrain-{profile}-{variant}"
    data = run / "frames" if variant == "agent_aware" else base / "agent_removed"
    return {
        "demos": home / f"demos-{profile}",
        "dataset": data,
        "run": run,
        "encoder": run / "encoder",
    }


def pretrain_config(profile: str, steps: int | None = None, variant: str = "ours"):
    """The `PretrainConfig` of a profile (ResNet50 @128 px for 'gpu', ResNet18 @32 px for 'cpu')."""
    from ag2jax.vision.pretrain import PretrainConfig
    from ag2jax.vision.resnet import EncoderConfig

    _check_variant(variant)
    p = get_profile(profile)
    n = steps or p.pretrain_steps
    return PretrainConfig(
        encoder=EncoderConfig(depth=p.encoder_depth, embed_dim=p.embed_dim, dtype=p.dtype),
        batch_clips=p.batch_clips,
        resolution=p.pretrain_resolution,
        num_steps=n,
        log_every=max(1, min(100, n // 10)),
        ckpt_every=max(1, min(1000, n)),
        loss="vip" if variant == "vip" else "tcn",
    )


def chain_paths(
    profile: str, out: str | pathlib.Path | None = None, variant: str = "ours"
) -> dict[str, pathlib.Path]:
    """:func:`default_paths`, or with ``out`` replacing ``<home>`` for all three stages
    (``out/demos``, ``out/agent_removed`` or ``out/frames``, run in ``out``)."""
    paths = default_paths(profile, variant)
    if out is None:
        return paths
    root = pathlib.Path(out)
    data = root / ("frames" if variant == "agent_aware" else "agent_removed")
    return {"demos": root / "demos", "dataset": data, "run": root, "encoder": root / "encoder"}


def prepare_data(
    profile: str = "cpu",
    out: str | pathlib.Path | None = None,
    seed: int = 0,
    log=print,
    variant: str = "ours",
    workers: int = 1,
) -> pathlib.Path:
    """The first two stages of :func:`run_chain` (make-demos, then agent removal, or the plain
    frames for 'agent_aware'), each skipped if its output exists; returns the dataset path."""
    from ag2jax.data.preprocess import preprocess

    log = log or (lambda msg: None)
    paths = chain_paths(profile, out, variant)
    prof = get_profile(profile)
    if not (paths["demos"] / MANIFEST).is_file():
        log(f"[pretrain] rendering demos into {paths['demos']}")
        make_demos(paths["demos"], profile, seed=seed, log=log, workers=workers)
    if not (paths["dataset"] / "manifest.json").is_file():
        masks = None if variant == "agent_aware" else str(paths["demos"] / "masks")
        what = (
            "copying the frames with the agent visible" if masks is None else "removing the agent"
        )
        log(f"[pretrain] {what} -> {paths['dataset']}")
        summary = preprocess(
            str(paths["demos"] / "videos"),
            masks,
            str(paths["dataset"]),
            resolution=prof.resolution,
            max_frames=prof.frames,
        )
        log(summary.format().splitlines()[0])
    return paths["dataset"]


def run_chain(
    profile: str = "cpu",
    out: str | pathlib.Path | None = None,
    steps: int | None = None,
    resume: bool = True,
    seed: int = 0,
    log=print,
    variant: str = "ours",
    max_seconds: float | None = None,
    workers: int = 1,
) -> pathlib.Path:
    """make-demos (if absent) -> preprocess (agent removal, if absent) -> pretrain; returns the
    encoder path. ``out`` replaces ``<home>`` for all three stages (:func:`chain_paths`).
    ``variant`` (:data:`VARIANTS`) picks the data and loss; ``max_seconds`` bounds the
    pretraining updates (see ``pretrain``); ``workers`` renders the demos in that many
    processes (see :func:`make_demos`).
    """
    from ag2jax.data.dataset import load_clip_dataset
    from ag2jax.vision.pretrain import pretrain

    data = prepare_data(profile, out, seed, log, variant, workers)
    cfg = pretrain_config(profile, steps, variant)
    res = pretrain(
        cfg,
        load_clip_dataset(data, resolution=cfg.resolution),
        chain_paths(profile, out, variant)["run"],
        resume=resume,
        max_seconds=max_seconds,
    )
    return res.encoder_path


def ensure_default_encoder(
    path: str | pathlib.Path | None = None, profile: str = "cpu", log=print
) -> pathlib.Path:
    """The default encoder directory, built by :func:`run_chain` if it does not exist yet.

    ``path`` (a pretraining run directory whose ``encoder/`` is wanted) defaults to
    ``default_paths(profile)['run']``. The 'cpu' encoder is a smoke-test encoder only.
    """
    run = pathlib.Path(path) if path is not None else default_paths(profile)["run"]
    enc = run / "encoder"
    if (enc / "encoder_config.json").is_file():
        return enc
    log(f"[ag2jax] no encoder at {enc}: building the default '{profile}' encoder")
    return run_chain(profile, out=run if path is not None else None, log=log)

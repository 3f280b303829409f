"""The chain from nothing to a table, as plain functions that return artifact directories.

    make_demos -> remove_agent -> pretrain_encoder -> train -> retarget -> (tables: eval/)

Each stage skips its work when its output exists (a demo manifest, a dataset manifest,
:func:`has_encoder`) and says so through ``log``. The CLI, ``make`` and
``ag2jax.train`` call these functions; ``ag2jax.train(cfg)`` never starts a pretraining:
:func:`default_encoder` builds the default encoder; ``train`` CLI / ``make train`` call it first.

Where the default chain lives (``$AG2JAX_HOME``, else ``~/.cache/ag2jax``)::

    <home>/demos-<profile>/                  make_demos     (videos/, masks/, demos.json)
    <home>/pretrain-<profile>/agent_removed  remove_agent   (clip dataset, agent inpainted)
    <home>/pretrain-<profile>/encoder        pretrain_encoder
    <home>/demos-<profile>-in-domain/ ...    the same chain on the in-domain demo set

Demo sets (``demo_set``, ``--demo-set``): 'out_of_domain' (default: demo-only object families in
sampled rooms, cameras away from every benchmark camera: the encoder never sees an evaluated scene)
or 'in_domain' (evaluated families jittered around the benchmark: the ablation "in-domain demos";
directories suffixed ``-in-domain``). Each stage folder records its demo set and families
(``demos.json``, the dataset's ``manifest.json``; older folders: inferred); a folder of the other
set is refused. Leave-family-out (``exclude``, ``pretrain --exclude-families F,...``): no clip of
those families; the chain's directories get the suffix ``-without-<f1>-<f2>``. Encoder variants on
the same demos (Table II): 'ours' (agent removed, TCN), 'agent_aware' (agent kept, TCN: our R3M
analog, its frames in ``pretrain-<profile>-agent_aware/frames``), 'vip' (agent removed, VIP loss,
in ``pretrain-<profile>-vip``, on the dataset of 'ours').
"""

from __future__ import annotations

import os
import pathlib
import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

from ag2jax.background import Job, in_order
from ag2jax.config import check_default_architecture, check_profile, demo_profile

if TYPE_CHECKING:
    from ag2jax.vision.pretrain_config import PretrainConfig

VARIANTS = ("ours", "agent_aware", "vip")
DEMO_SETS = ("out_of_domain", "in_domain")  # = ag2jax.data.demo_scenes.DEMO_SETS (checked)
DEFAULT_DEMO_SET = "out_of_domain"
# demo rendering and agent removal (CPU-bound): half the cores, at most 6 processes or threads
DEFAULT_WORKERS = max(1, min(6, (os.cpu_count() or 2) // 2))
_SET_SUFFIX = {"out_of_domain": "", "in_domain": "-in-domain"}
DEMO_MANIFEST = "demos.json"  # written by ag2jax.data.demos.make_demos
DATASET_MANIFEST = "manifest.json"  # written by the agent-removal preprocessing
ENCODER_CONFIG = "encoder_config.json"  # written by ag2jax.vision.encoder_artifact.save_encoder

Log = Callable[[str], None] | None


def has_encoder(folder: pathlib.Path) -> bool:
    """Whether ``folder`` holds a saved encoder (its ``encoder_config.json``)."""
    return (pathlib.Path(folder) / ENCODER_CONFIG).is_file()


def _say(log: Log, msg: str) -> None:
    if log:
        log(msg)


def ag2jax_home() -> pathlib.Path:
    """Root of generated artifacts: ``$AG2JAX_HOME`` if set, else ``~/.cache/ag2jax``."""
    return pathlib.Path(os.environ.get("AG2JAX_HOME", pathlib.Path.home() / ".cache" / "ag2jax"))


def check_variant(variant: str) -> str:
    """``variant`` if it is one of :data:`VARIANTS`, else a ValueError naming them."""
    if variant not in VARIANTS:
        raise ValueError(f"unknown pretraining variant {variant!r}; valid: {', '.join(VARIANTS)}")
    return variant


def check_demo_set(demo_set: str) -> str:
    """``demo_set`` if it is one of :data:`DEMO_SETS`, else a ValueError naming them."""
    if demo_set not in DEMO_SETS:
        raise ValueError(f"unknown demo set {demo_set!r}; valid: {', '.join(DEMO_SETS)}")
    return demo_set


def demo_families(exclude: Sequence[str] = (), demo_set: str = DEFAULT_DEMO_SET) -> tuple[str, ...]:
    """The families of ``demo_set`` left after leaving out ``exclude`` (ValueError naming the
    set's families for one outside it, or when none is left)."""
    from ag2jax.data.demo_scenes import DEMO_SETS as FAMILIES_OF

    families = FAMILIES_OF[check_demo_set(demo_set)]
    bad = sorted(set(exclude) - set(families))
    if bad:
        raise ValueError(
            f"unknown demo families {bad} in demo set {demo_set!r}; valid: {', '.join(families)}"
        )
    kept = tuple(f for f in families if f not in exclude)
    if not kept:
        raise ValueError(f"excluding {sorted(exclude)} leaves no demo family")
    return kept


def _refuse_other_set(folder: pathlib.Path, demo_set: str | None) -> None:
    """ValueError (one line) if ``folder`` holds another demo set than ``demo_set`` (None: any)."""
    from ag2jax.data.manifest import folder_demo_set

    have = folder_demo_set(folder)
    if None not in (have, demo_set) and have != demo_set:
        raise ValueError(
            f"{folder} holds {have} demos, not {demo_set}: choose another --out "
            f"(or --demo-set {have})"
        )


def chain_paths(
    profile: str,
    out: str | pathlib.Path | None = None,
    variant: str = "ours",
    exclude: Sequence[str] = (),
    demo_set: str = DEFAULT_DEMO_SET,
) -> dict[str, pathlib.Path]:
    """``demos``, ``dataset``, ``run`` and ``encoder`` directories of the chain.

    Default: the layout in the module docstring (suffixed for the in-domain set and for
    ``exclude``). ``out`` replaces ``<home>`` for all stages: ``out/demos``,
    ``out/agent_removed`` (or ``out/frames`` for 'agent_aware'), run in ``out``.
    """
    check_profile(profile)
    check_variant(variant)
    demo_families(exclude, demo_set)
    if out is not None:
        root = pathlib.Path(out)
        data = root / ("frames" if variant == "agent_aware" else "agent_removed")
        return {"demos": root / "demos", "dataset": data, "run": root, "encoder": root / "encoder"}
    home = ag2jax_home()
    sfx = _SET_SUFFIX[demo_set]
    sfx += "-without-" + "-".join(sorted(set(exclude))) if exclude else ""
    base = home / f"pretrain-{profile}{sfx}"
    run = base if variant == "ours" else home / f"pretrain-{profile}{sfx}-{variant}"
    data = run / "frames" if variant == "agent_aware" else base / "agent_removed"
    return {
        "demos": home / f"demos-{profile}{sfx}",
        "dataset": data,
        "run": run,
        "encoder": run / "encoder",
    }


def default_paths(
    profile: str,
    variant: str = "ours",
    exclude: Sequence[str] = (),
    demo_set: str = DEFAULT_DEMO_SET,
) -> dict[str, pathlib.Path]:
    """:func:`chain_paths` of the default location (``<home>``)."""
    return chain_paths(profile, None, variant, exclude, demo_set)


def pretrain_config(
    profile: str, steps: int | None = None, variant: str = "ours", seed: int = 0
) -> PretrainConfig:
    """The ``PretrainConfig`` of a profile's default encoder (``steps`` overrides its count;
    ``seed`` seeds its initialisation, batches and negatives)."""
    from ag2jax.vision.pretrain_config import PretrainConfig

    check_variant(variant)
    p = demo_profile(profile)
    n = steps or p.pretrain_steps
    return PretrainConfig(
        encoder=p.encoder_config(),
        batch_clips=p.batch_clips,
        resolution=p.pretrain_resolution,
        num_steps=n,
        log_every=max(1, min(100, n // 10)),
        ckpt_every=max(1, min(1000, n)),
        loss="vip" if variant == "vip" else "tcn",
        seed=seed,
    )


def make_demos(
    profile: str,
    out: pathlib.Path,
    seed: int = 0,
    workers: int = DEFAULT_WORKERS,
    log: Log = print,
    exclude: Sequence[str] = (),
    demo_set: str = DEFAULT_DEMO_SET,
) -> pathlib.Path:
    """Stage 1: the profile's demo videos + agent masks of ``demo_set`` in ``out`` (skipped if
    present; a ValueError if ``out`` holds another set's demos, clips of a family that
    ``exclude`` leaves out or another ``seed``'s demos)."""
    from ag2jax.data import demos
    from ag2jax.data.manifest import refuse_other_demos

    families = demo_families(exclude, demo_set)
    if (out / DEMO_MANIFEST).is_file():
        _refuse_other_set(out, demo_set)
        refuse_other_demos(out, exclude, seed)
        _say(log, f"[pipeline] demos: {out} exists, skipped")
        return out
    what = f" without {', '.join(sorted(exclude))}" if exclude else ""
    _say(log, f"[pipeline] rendering {demo_set} demos{what} into {out}")
    demos.make_demos(out, profile, seed=seed, log=log, workers=workers, families=families)
    return out


def remove_agent(
    profile: str,
    demos_dir: pathlib.Path,
    out: pathlib.Path,
    keep_agent: bool = False,
    log: Log = print,
    workers: int = DEFAULT_WORKERS,
) -> pathlib.Path:
    """Stage 2: the clip dataset in ``out``: the agent masked out and inpainted (or kept, for
    ``keep_agent``, the agent-aware baseline), its manifest recording the demos' set and
    families; skipped if present (a ValueError if it holds another demo set than ``demos_dir``)."""
    from ag2jax.data.manifest import annotate_manifest, folder_demo_set, folder_families
    from ag2jax.data.preprocess import preprocess

    demo_set = folder_demo_set(demos_dir)
    if (out / DATASET_MANIFEST).is_file():
        _refuse_other_set(out, demo_set)
        _say(log, f"[pipeline] dataset: {out} exists, skipped")
        return out
    prof = demo_profile(profile)
    masks = None if keep_agent else str(demos_dir / "masks")
    what = "copying the frames with the agent visible" if keep_agent else "removing the agent"
    _say(log, f"[pipeline] {what} -> {out}")
    summary = preprocess(
        str(demos_dir / "videos"),
        masks,
        str(out),
        resolution=prof.resolution,
        max_frames=prof.frames,
        workers=workers,
    )
    annotate_manifest(out, {"demo_set": demo_set, "families": folder_families(demos_dir)})
    _say(log, summary.format().splitlines()[0])
    return out


def prepare_data(
    profile: str = "cpu",
    out: str | pathlib.Path | None = None,
    seed: int = 0,
    log: Log = print,
    variant: str = "ours",
    workers: int = DEFAULT_WORKERS,
    exclude: Sequence[str] = (),
    demo_set: str = DEFAULT_DEMO_SET,
) -> pathlib.Path:
    """Stages 1-2 for ``variant`` (demos of ``demo_set`` without the ``exclude`` families);
    returns the dataset directory."""
    paths = chain_paths(profile, out, variant, exclude, demo_set)
    demos_dir = make_demos(profile, paths["demos"], seed, workers, log, exclude, demo_set)
    keep = variant == "agent_aware"
    return remove_agent(profile, demos_dir, paths["dataset"], keep, log, workers)


def pretrain_encoder(
    profile: str = "cpu",
    out: str | pathlib.Path | None = None,
    steps: int | None = None,
    resume: bool = True,
    seed: int = 0,
    log: Log = print,
    variant: str = "ours",
    max_seconds: float | None = None,
    workers: int = DEFAULT_WORKERS,
    exclude: Sequence[str] = (),
    demo_set: str = DEFAULT_DEMO_SET,
    after_update_compile: Job = None,
) -> pathlib.Path:
    """Stages 1-3: demos, dataset, then pretraining (resumed if interrupted); returns the
    encoder directory, which records its demo set and families (`ag2jax.eval.encoders`).
    Unless the encoder exists, the update compiles on a thread during stages 1-2, then
    ``after_update_compile`` (`train`'s run programs) on that thread: the two never compete;
    the chain returns once both are done. ``max_seconds`` bounds the updates; ``seed`` samples
    the demos and seeds the pretraining (its init, batches and negatives)."""
    from ag2jax.data.dataset import load_clip_dataset
    from ag2jax.eval.encoders import write_provenance
    from ag2jax.vision.pretrain import pretrain
    from ag2jax.vision.pretrain_step import precompile_train_step

    cfg = pretrain_config(profile, steps, variant, seed)
    paths = chain_paths(profile, out, variant, exclude, demo_set)
    cold = not has_encoder(paths["encoder"])
    update = (lambda: precompile_train_step(cfg)) if cold else None
    with in_order(update, after_update_compile) as (update_compiled, _):
        data = prepare_data(profile, out, seed, log, variant, workers, exclude, demo_set)
        t0 = time.perf_counter()
        if update_compiled is not None:
            update_compiled.result()  # before the first update, which would compile it again
        t1 = time.perf_counter()
        dataset = load_clip_dataset(data, resolution=cfg.resolution, workers=workers)
        _say(log, f"[pipeline] compile wait {t1 - t0:.1f}s, load {time.perf_counter() - t1:.1f}s")
        res = pretrain(cfg, dataset, paths["run"], resume=resume, max_seconds=max_seconds)
    write_provenance(res.encoder_path, demo_set, demo_families(exclude, demo_set))
    return res.encoder_path


def default_encoder(
    profile: str = "cpu", log: Log = print, demo_set: str = DEFAULT_DEMO_SET, after: Job = None
) -> pathlib.Path:
    """The profile's default encoder directory (of ``demo_set``'s demos), built by
    :func:`pretrain_encoder` first if it does not exist yet (saying so; ``after`` is its
    ``after_update_compile``, not run when the encoder exists); a ValueError if its
    chain's demos or dataset hold another demo set (e.g. a folder from before demo sets)."""
    paths = default_paths(profile, demo_set=demo_set)
    enc = paths["encoder"]
    if has_encoder(enc):
        for stage in ("demos", "dataset"):
            _refuse_other_set(paths[stage], demo_set)
        check_default_architecture(enc, profile)
        return enc
    _say(
        log,
        f"[pipeline] no default '{profile}' encoder at {enc}: building it "
        "(demo videos -> agent removal -> TCN pretraining); pass --encoder DIR to skip",
    )
    return pretrain_encoder(profile, log=log, demo_set=demo_set, after_update_compile=after)


def retarget(run_dir: str | pathlib.Path, video: bool = True, log: Log = print) -> pathlib.Path:
    """Stage 5: the run's proxy trajectory retargeted to the Panda, in ``RUN_DIR/retarget``."""
    from ag2jax.retarget.run import run_retarget

    run_retarget(run_dir, video=video, log=log or (lambda m: None))
    return pathlib.Path(run_dir) / "retarget"

"""How much of the manipulated object the pretraining's agent removal keeps, per demo family.

    python benchmarks/mask_coverage.py --out benchmarks/results/cpu_<date>/mask_coverage

Renders ``--clips`` demo clips of every family (`ag2jax.data.demos.sample_demos`, seed
``--seed``) at ``--resolution`` twice: as the demo set has them (avatar visible, its mask) and
with the avatar moved out of view (`ag2jax.data.demo_render.make_clip_fn` with ``hidden``), the
frame the agent removal should reproduce. The pretraining's agent removal
(`ag2jax.data.agent_removal.remove_agent`, default config: dilated mask, temporal median,
inpainting) is applied to the first and compared with the second on the pixels of the moving
object (its body's geoms in the hidden render) over the frames in which it moves
(u_g <= u <= u_m of the clip's timing). Per clip, over those frames:

    erased    = |O ∩ dilate(M)| / |O|          O: the object's pixels, M: the avatar's mask
    restored  = |{p in O ∩ dilate(M): max_c |removed_p - hidden_p| <= tol}| / |O ∩ dilate(M)|
    kept      = 1 - erased + erased * restored   (the object's pixels the encoder sees right)

Per family: the means over its clips, the object's mean pixel count, and the set it belongs
to (out_of_domain: the default encoder's demos; in_domain: the ablation's). Writes
``mask_coverage.{md,csv,json}`` to --out; ``--dilate R,...`` repeats the comparison with other
mask dilation radii (the same renders).
"""

from __future__ import annotations

import pathlib
import time

import numpy as np

from ag2jax.eval import bench

FIELDS = ("family", "demo_set", "dilate", "clips", "object_px", "erased", "restored", "kept")


def clip_coverage(
    rgb: np.ndarray,
    mask: np.ndarray,
    hidden_rgb: np.ndarray,
    obj: np.ndarray,
    tol: int,
    dilate: float | None = None,
) -> tuple[float, float, float, float]:
    """(object pixels per frame, erased, restored, kept) of one clip's moving frames: the
    module docstring's formulas, ``obj`` [T,H,W] bool the object's pixels of the hidden render;
    ``dilate``: the mask's dilation radius at 128 px (None: the agent removal's default)."""
    from ag2jax.data.agent_removal import AgentRemovalConfig, dilate_masks, remove_agent

    cfg = AgentRemovalConfig() if dilate is None else AgentRemovalConfig(dilate_radius=dilate)
    removed = remove_agent(rgb, mask, cfg)
    dil = dilate_masks(mask, cfg.dilation_px(*mask.shape[1:]))
    n_obj = int(obj.sum())
    if n_obj == 0:
        return 0.0, float("nan"), float("nan"), float("nan")
    hit = obj & dil
    err = np.abs(removed.astype(np.int16) - hidden_rgb.astype(np.int16)).max(-1) <= tol
    erased = hit.sum() / n_obj
    restored = (hit & err).sum() / hit.sum() if hit.any() else 1.0
    return n_obj / len(obj), float(erased), float(restored), float(1 - erased + erased * restored)


def family_rows(
    clips: int,
    seed: int,
    resolution: int,
    frames: int,
    tol: int,
    families: tuple[str, ...],
    dilate: tuple[float | None, ...] = (None,),
) -> list[dict]:
    """One row per demo family of ``families`` and dilation radius (module docstring),
    rendering ``clips`` clips of each family once."""
    import jax

    from ag2jax.data import demo_render as R
    from ag2jax.data import demo_scenes as S
    from ag2jax.data.agent_removal import AgentRemovalConfig
    from ag2jax.data.demos import check_families, sample_demos

    check_families(families)  # before any family renders
    rows = []
    for fam in families:
        per: dict[float | None, list[tuple[float, float, float, float]]] = {r: [] for r in dilate}
        fn, template = None, None
        for s in sample_demos(clips, seed, (fam,)):
            v = R.build_variant(s)
            template = v.mx if template is None else template
            mx = R.same_structure(v.mx, template)
            fn = fn or R.make_clip_fn(v, resolution, resolution, hidden=True)
            rgb, mask, hid_rgb, hid_geom = jax.device_get(fn(mx, R.clip_inputs(v, s, frames)))
            if np.isin(hid_geom, v.avatar_geoms).any():
                raise RuntimeError(f"{fam}: the hidden avatar is still in view")
            u = np.linspace(0.0, 1.0, frames)
            moving = (u >= s.timing[1]) & (u <= s.timing[2])
            obj = np.isin(hid_geom, np.flatnonzero(v.m.geom_bodyid == v.object_body))
            clip = (rgb[moving], mask[moving], hid_rgb[moving], obj[moving], tol)
            for r in dilate:
                per[r].append(clip_coverage(*clip, dilate=r))
        sets = [k for k, fams in S.DEMO_SETS.items() if fam in fams]
        for r in dilate:
            px, er, rs, kp = (float(np.nanmean(c)) for c in zip(*per[r]))
            rad = AgentRemovalConfig().dilate_radius if r is None else r
            rows.append(
                dict(
                    family=fam,
                    demo_set=",".join(sets),
                    dilate=rad,
                    clips=clips,
                    object_px=round(px, 1),
                    erased=round(er, 3),
                    restored=round(rs, 3),
                    kept=round(kp, 3),
                )
            )
            print(f"[mask-coverage] {fam} dilate {rad:g}: erased {er:.3f}, kept {kp:.3f}")
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = bench.parser(__doc__)
    ap.add_argument("--clips", type=int, default=6, help="clips per family")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--resolution", type=int, default=128)
    ap.add_argument("--frames", type=int, default=48, help="frames per clip (the demo sets')")
    ap.add_argument("--tol", type=int, default=24, help="colour tolerance, 0-255 per channel")
    ap.add_argument("--families", default=None, help="comma-separated (default: every family)")
    ap.add_argument(
        "--dilate",
        default=None,
        help="comma-separated mask dilation radii at 128 px (default: the agent removal's)",
    )
    ap.add_argument("--out", required=True)
    a = ap.parse_args(argv)
    from ag2jax.data import demo_scenes as S

    fams = tuple(a.families.split(",")) if a.families else S.FAMILIES
    radii = tuple(float(r) for r in a.dilate.split(",")) if a.dilate else (None,)
    t0 = time.perf_counter()
    try:
        rows = family_rows(a.clips, a.seed, a.resolution, a.frames, a.tol, fams, radii)
    except ValueError as e:
        raise SystemExit(f"error: {e}") from None
    note = (
        f"{a.clips} clips per family at {a.resolution} px, seed {a.seed}, frames in which the "
        f"object moves; tolerance {a.tol}/255; {time.perf_counter() - t0:.0f} s"
    )
    md = bench.write_rows(
        pathlib.Path(a.out) / "mask_coverage", rows, FIELDS, note=note, meta={"args": vars(a)}
    )
    print(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

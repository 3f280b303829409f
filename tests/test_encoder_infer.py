"""Folded inference encoder (ag2jax.vision.infer) against the reference Flax encoder, on CPU.

ResNet-50 at 32 px with randomised BatchNorm (scale, bias and running statistics redrawn,
``infer_check.randomize_batch_norm``), on a goal, 5 frames blending it into another image and 2
other images. Stated bounds, relative embedding error ``max_i ||z_i - r_i|| / ||r_i||`` against
the float32 reference in eval mode:

    folded float32   <= 1e-4
    folded bfloat16  <= 0.08, and <= 1.5 x the bfloat16 reference's own error + 0.005
    fp8 (e4m3)       <= 0.5 (3 mantissa bits through 53 convs), S error <= 0.1

and the order of ``S = -||z_t - z_goal||`` over the frames is the reference's in every path.
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from ag2jax.vision.folded import FP8_DTYPE, FP8_MAX, check_folded
from ag2jax.vision.infer import (
    InferSpec,
    embed_fn,
    encoder_flops,
    fold_encoder,
    spec_for,
)
from ag2jax.vision.infer_check import (
    random_variables,
    randomize_batch_norm,
    relative_error,
    similarity_ranks,
)
from ag2jax.vision.infer_fp8 import quantize_conv
from ag2jax.vision.resnet import EncoderConfig, embed

SIZE = 32
CFG = EncoderConfig(depth=50, embed_dim=256, dtype="float32")
BLEND = (0.15, 0.3, 0.5, 0.75, 1.0)  # frames 1..5: goal (row 0) blended into another image


def _smooth_images(n, seed, size=SIZE):
    lo = np.random.default_rng(seed).integers(0, 256, (n, 8, 8, 3)).astype(np.float32)
    up = jax.image.resize(lo, (n, size, size, 3), "linear")
    return np.asarray(up).round().clip(0, 255).astype(np.uint8)


def _check_set():
    goal, other = _smooth_images(2, seed=3)
    a = np.asarray(BLEND)[:, None, None, None]
    frames = ((1 - a) * goal.astype(np.float32) + a * other).round().astype(np.uint8)
    return np.concatenate([goal[None], frames, _smooth_images(2, seed=4)])


def _ranks(z):
    z = np.asarray(z)
    return similarity_ranks(z[1 : 1 + len(BLEND)], z[0])


def _s(z):
    z = np.asarray(z, np.float64)
    return -np.linalg.norm(z[1 : 1 + len(BLEND)] - z[0], axis=1)


@pytest.fixture(scope="module")
def setup():
    variables = random_variables(CFG, seed=0)
    variables = randomize_batch_norm(variables, CFG, _smooth_images(32, seed=1), seed=0)
    images = jnp.asarray(_check_set())
    ref_fn = jax.jit(lambda v, x: embed(v, x, CFG))
    ref = np.asarray(ref_fn(variables, images))
    spec = InferSpec(depth=50, precision="float32")
    compiled = embed_fn(spec).lower(fold_encoder(variables, spec), images).compile()
    return {"v": variables, "x": images, "ref": ref, "ref_fn": ref_fn, "f32": compiled}


def test_reference_setup_is_meaningful(setup):
    """The blend frames move monotonically away from the goal with gaps well above every
    bound's effect, and the statistics are far from the (0, 1) of a fresh init."""
    s = _s(setup["ref"])
    assert np.all(np.diff(s) < -0.03 * np.abs(s).max()), s
    stats = jax.tree.leaves(setup["v"]["batch_stats"]["stage2_block1"])
    assert max(float(jnp.abs(a - 1).max()) for a in stats) > 0.5


def test_folded_float32_matches_reference(setup):
    spec = InferSpec(depth=50, precision="float32")
    z = setup["f32"](fold_encoder(setup["v"], spec), setup["x"])
    assert z.dtype == jnp.float32 and z.shape == setup["ref"].shape
    assert relative_error(z, setup["ref"]) <= 1e-4
    assert np.array_equal(_ranks(z), _ranks(setup["ref"]))


def test_one_executable_serves_every_encoder_and_folding_matters(setup):
    """The compiled f32 program takes any folded tree of the architecture: a second encoder
    matches its own reference; the first encoder folded with the running statistics replaced
    by mean 0 / var 1 does not match (so the test above would catch a fold ignoring them)."""
    spec = InferSpec(depth=50, precision="float32")
    params = jax.tree_util.tree_map_with_path(
        lambda p, a: a * 1.2 if p[-1].key == "kernel" else a, setup["v"]["params"]
    )
    other = {"params": params, "batch_stats": setup["v"]["batch_stats"]}
    z = setup["f32"](fold_encoder(other, spec), setup["x"])
    assert relative_error(z, setup["ref_fn"](other, setup["x"])) <= 1e-4
    trivial = jax.tree_util.tree_map_with_path(
        lambda p, a: jnp.zeros_like(a) if p[-1].key == "mean" else jnp.ones_like(a),
        setup["v"]["batch_stats"],
    )
    wrong = setup["f32"](fold_encoder({**setup["v"], "batch_stats": trivial}, spec), setup["x"])
    assert relative_error(wrong, setup["ref"]) > 0.1


def test_folded_bfloat16_within_bound(setup):
    spec = spec_for(dataclasses.replace(CFG, dtype="bfloat16"))
    folded = fold_encoder(setup["v"], spec)
    assert folded["blocks"][0]["conv1"]["w"].dtype == jnp.bfloat16
    z = embed_fn(spec)(folded, setup["x"])
    bf16_cfg = dataclasses.replace(CFG, dtype="bfloat16")
    ref_bf16 = jax.jit(lambda v, x: embed(v, x, bf16_cfg))(setup["v"], setup["x"])
    err, ref_err = relative_error(z, setup["ref"]), relative_error(ref_bf16, setup["ref"])
    assert err <= 0.08 and err <= 1.5 * ref_err + 0.005, (err, ref_err)
    assert np.array_equal(_ranks(z), _ranks(setup["ref"]))


def test_fp8_within_bound(setup):
    spec = InferSpec(depth=50, precision="fp8")
    folded = fold_encoder(setup["v"], spec, calib_images=jnp.asarray(_smooth_images(8, seed=5)))
    conv = folded["blocks"][3]["conv2"]
    assert conv["w"].dtype == FP8_DTYPE and float(conv["x_scale"]) > 0
    assert folded["stem"]["w"].dtype == jnp.bfloat16  # 3-channel stem stays bf16
    z = embed_fn(spec)(folded, setup["x"])
    assert relative_error(z, setup["ref"]) <= 0.5
    s, s_ref = _s(z), _s(setup["ref"])
    assert np.max(np.abs(s - s_ref)) / np.max(np.abs(s_ref)) <= 0.1
    assert np.array_equal(_ranks(z), _ranks(setup["ref"]))


def test_fp8_quantization_rounds_to_e4m3():
    """q_w fills [-448, 448] and dequantises within e4m3's half-ulp (2^-4 relative) wherever
    |w| / s_w is a normal e4m3 number (>= 2^-6)."""
    w = jnp.asarray(np.random.default_rng(0).normal(size=(3, 3, 16, 32)), jnp.float32)
    spec = InferSpec(depth=50, precision="fp8")
    conv = quantize_conv({"w": w, "b": jnp.zeros(32)}, jnp.float32(6.0), spec, margin=1.0)
    q = np.asarray(conv["w"].astype(jnp.float32))
    assert np.abs(q).max() == FP8_MAX
    assert float(conv["x_scale"]) == pytest.approx(6.0 / FP8_MAX)
    back = q * float(conv["w_scale"])
    normal = np.abs(np.asarray(w)) / float(conv["w_scale"]) >= 2.0**-6
    rel = np.abs(back - np.asarray(w))[normal] / np.abs(np.asarray(w))[normal]
    assert rel.max() <= 2.0**-4 + 1e-6 and rel.mean() > 1e-3  # really rounded, not passed through


def test_resnet18_nchw_matches_reference():
    """Basic blocks, the CPU profile's narrow width and the NCHW / OIHW layout against the
    reference (float32)."""
    cfg = EncoderConfig(depth=18, embed_dim=32, dtype="float32", width=16)
    v = random_variables(cfg, seed=2)
    v = randomize_batch_norm(v, cfg, None, seed=1)  # random statistics: f32 check only
    x = jnp.asarray(_smooth_images(3, seed=7))
    spec = spec_for(cfg, layout="NCHW")
    folded = fold_encoder(v, spec)
    assert folded["stem"]["w"].shape == (16, 3, 7, 7)
    z = embed_fn(spec)(folded, x)
    assert relative_error(z, jax.jit(lambda v, x: embed(v, x, cfg))(v, x)) <= 1e-4


def test_flops_match_published_counts():
    """2 x the multiply-adds torchvision lists (ResNet50 4.09 G, ResNet18 1.81 G at 224 px)."""
    assert encoder_flops(50, 1000, 224) / 2e9 == pytest.approx(4.09, rel=0.01)
    assert encoder_flops(18, 1000, 224) / 2e9 == pytest.approx(1.81, rel=0.01)
    assert encoder_flops(50, 1024, 128) < encoder_flops(50, 1024, 224) / 2.5
    narrow = encoder_flops(18, 128, 32, width=16) / encoder_flops(18, 128, 32)
    assert 1 / 16 < narrow < 1 / 12  # the convs scale with width^2, the stem with width


def test_bad_specs_and_trees_are_refused(setup):
    with pytest.raises(ValueError, match="valid choices"):
        InferSpec(precision="int8")
    with pytest.raises(ValueError, match="valid choices"):
        InferSpec(layout="HWCN")
    with pytest.raises(ValueError, match="fp8_stages"):
        InferSpec(precision="fp8", fp8_stages=(5,))
    with pytest.raises(ValueError, match="calib_images"):
        fold_encoder(setup["v"], InferSpec(precision="fp8"))
    with pytest.raises(ValueError, match="calib_images"):
        fold_encoder(setup["v"], InferSpec(precision="bfloat16"), calib_images=setup["x"])
    with pytest.raises(ValueError, match="float16"):
        spec_for(dataclasses.replace(CFG, dtype="float16"))
    bf16 = fold_encoder(setup["v"], InferSpec(precision="bfloat16"))
    with pytest.raises(ValueError, match="fold with the same spec"):
        check_folded(bf16, InferSpec(precision="float32"))
    with pytest.raises(ValueError, match="layout"):
        check_folded(bf16, InferSpec(precision="bfloat16", layout="NCHW"))
    with pytest.raises(ValueError, match="ResNet-18"):
        check_folded(bf16, InferSpec(depth=18, precision="bfloat16"))
    with pytest.raises(ValueError, match="not a ResNet-18"):
        fold_encoder(setup["v"], InferSpec(depth=18))

"""ResNet encoder: shapes/dtypes, normalisation, BN modes, input validation, jit/scan, artifact
I/O.

The variables are drawn by NumPy (``infer_check.random_variables``) in the tree ``init_encoder``
returns (checked without running it: its compile costs more than the encoder's), and every
inference embedding is of a batch of 4, so ``embed`` compiles once per image size.
"""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from ag2jax.eval import compiles
from ag2jax.vision.encoder_artifact import load_encoder, save_encoder
from ag2jax.vision.infer_check import random_variables
from ag2jax.vision.resnet import (
    IMAGENET_MEAN,
    IMAGENET_STD,
    EncoderConfig,
    ImageNetNormalize,
    build_encoder,
    embed,
    embed_train,
    init_encoder,
)

CFG = EncoderConfig(depth=18, embed_dim=16)


@pytest.fixture(scope="module")
def variables():
    return random_variables(CFG, seed=0)


@pytest.fixture(scope="module")
def embed_jit():
    return jax.jit(lambda v, x: embed(v, x, CFG))


def _images(n, size, seed=0):
    return np.random.default_rng(seed).integers(0, 256, (n, size, size, 3), dtype=np.uint8)


def test_default_config_is_resnet50_bf16():
    cfg = EncoderConfig()
    assert (cfg.depth, cfg.embed_dim, cfg.dtype) == (50, 1024, "bfloat16")
    dummy = jnp.zeros((1, 64, 64, 3), jnp.uint8)
    shapes = jax.eval_shape(lambda: build_encoder(cfg).init(jax.random.PRNGKey(0), dummy))
    n_params = sum(int(np.prod(s.shape)) for s in jax.tree.leaves(shapes["params"]))
    # ResNet-50 trunk (~23.5M) + 2048x1024 head.
    assert 25_000_000 < n_params < 26_000_000, n_params
    assert "conv3" in shapes["params"]["stage1_block1"]  # bottleneck blocks


def test_init_encoder_tree(variables):
    """``init_encoder``'s output (shapes and dtypes, traced not run): float32 params and BN
    statistics of basic blocks; the module's variables have exactly that tree."""
    init = jax.eval_shape(lambda key: init_encoder(CFG, key, 32), jax.random.PRNGKey(0))
    assert set(init) == {"params", "batch_stats"}
    assert all(leaf.dtype == jnp.float32 for leaf in jax.tree.leaves(init))
    assert "conv3" not in init["params"]["stage1_block1"]  # basic blocks for depth 18
    assert jax.tree.structure(init) == jax.tree.structure(variables)
    assert [(a.shape, a.dtype) for a in jax.tree.leaves(init)] == [
        (a.shape, a.dtype) for a in jax.tree.leaves(variables)
    ]


@pytest.mark.parametrize("size", [32, 64])
def test_shapes_and_dtypes(variables, embed_jit, size):
    z = embed_jit(variables, _images(4, size))
    assert z.shape == (4, CFG.embed_dim) and z.dtype == jnp.float32
    assert np.all(np.isfinite(np.asarray(z)))


def test_compute_dtype_is_bf16(variables):
    _, inter = jax.eval_shape(  # dtypes only: no compilation needed
        lambda v, x: build_encoder(CFG).apply(v, x, capture_intermediates=True),
        variables,
        _images(1, 32),
    )
    assert inter["intermediates"]["stem_conv"]["__call__"][0].dtype == jnp.bfloat16
    assert inter["intermediates"]["head"]["__call__"][0].dtype == jnp.float32


def test_imagenet_normalisation_inside_module(variables):
    gray = np.full((1, 32, 32, 3), 128, np.uint8)
    capture = lambda mdl, name: isinstance(mdl, ImageNetNormalize)  # noqa: E731
    # only the captured normaliser output is returned: the rest of the network is dead code
    inter = jax.jit(lambda v, x: build_encoder(CFG).apply(v, x, capture_intermediates=capture)[1])(
        variables, gray
    )
    normed = np.asarray(inter["intermediates"]["normalize"]["__call__"][0])
    want = (128 / 255 - np.array(IMAGENET_MEAN)) / np.array(IMAGENET_STD)
    np.testing.assert_allclose(normed[0, 5, 7], want, rtol=1e-6)
    assert normed.shape == gray.shape and normed.dtype == np.float32


def test_train_and_inference_batchnorm_differ(variables, embed_jit):
    x = _images(4, 32, seed=1)
    z_inf = np.asarray(embed_jit(variables, x))
    z_train, new_stats = jax.jit(lambda v, x: embed_train(v, x, CFG))(variables, x)
    assert not np.allclose(z_inf, np.asarray(z_train), atol=1e-3)
    old_mean = np.asarray(variables["batch_stats"]["stem_bn"]["mean"])
    new_mean = np.asarray(new_stats["stem_bn"]["mean"])
    assert not np.allclose(old_mean, new_mean)
    # Inference is per-sample: an image's embedding does not depend on the rest of the batch.
    np.testing.assert_allclose(
        np.asarray(embed_jit(variables, np.concatenate([x[:1], x[:1], x[2:]]))[0]),
        z_inf[0],
        rtol=1e-5,
        atol=1e-5,
    )


@pytest.mark.parametrize("depth", [0, 101, 51, "50"])
def test_bad_depth_names_choices(depth):
    with pytest.raises(ValueError, match="18, 34, 50"):
        EncoderConfig(depth=depth)


def test_bad_dtype_and_embed_dim():
    with pytest.raises(ValueError, match="bfloat16"):
        EncoderConfig(dtype="float8")
    with pytest.raises(ValueError, match="embed_dim"):
        EncoderConfig(embed_dim=0)
    with pytest.raises(ValueError, match=r"width=2 must be an integer in \[4, 256\]"):
        EncoderConfig(width=2)


def test_width_scales_the_stages_and_round_trips():
    """``width`` w: stem and stages w, 2w, 4w, 8w; stored in the config dict, and a dict from
    before the field (no ``width``) reads as the standard 64."""
    cfg = EncoderConfig(depth=18, embed_dim=8, dtype="float32", width=16)
    shapes = jax.eval_shape(lambda k: init_encoder(cfg, k, 32), jax.random.PRNGKey(0))["params"]
    assert shapes["stem_conv"]["kernel"].shape == (7, 7, 3, 16)
    assert shapes["stage4_block2"]["conv2"]["kernel"].shape == (3, 3, 128, 128)
    assert EncoderConfig.from_dict(cfg.to_dict()) == cfg
    old = {"depth": 18, "embed_dim": 8, "dtype": "float32"}
    assert EncoderConfig.from_dict(old).width == 64
    assert EncoderConfig.from_dict(old).to_dict() == old  # stored records keep their hash


@pytest.mark.parametrize(
    "images, match",
    [
        (np.zeros((2, 32, 32, 3), np.float32), "uint8"),
        (np.zeros((32, 32, 3), np.uint8), r"rank 4"),
        (np.zeros((2, 32, 32, 4), np.uint8), r"\(2, 32, 32, 4\)"),
        ([[1, 2, 3]], "array"),
    ],
)
def test_bad_images_raise(variables, images, match):
    with pytest.raises(ValueError, match=match):
        embed(variables, images, CFG)


def test_embed_inside_jit_and_scan(variables, embed_jit):
    x = _images(4, 32, seed=2)
    whole = np.asarray(embed_jit(variables, x))

    @jax.jit
    def chunked(v, xs):  # weights are an argument of the scanned body, not a global
        return jax.lax.scan(lambda c, xb: (c, embed(v, xb, CFG)), 0, xs)[1]

    parts = np.asarray(chunked(variables, x.reshape(2, 2, 32, 32, 3))).reshape(4, -1)
    np.testing.assert_allclose(
        parts, whole, rtol=2e-2, atol=2e-2
    )  # bf16 compute, different batch shapes
    assert np.abs(whole).max() > 1e-3


def test_save_load_round_trip_and_refuse_overwrite(variables, embed_jit, tmp_path):
    path = tmp_path / "enc"
    save_encoder(path, variables, CFG)
    c0 = compiles.counts()
    loaded, cfg = load_encoder(path)
    assert (compiles.counts() - c0).programs == 0  # a transfer, not a copy program per shape
    assert cfg == CFG
    assert jax.tree.structure(loaded) == jax.tree.structure(variables)
    for a, b in zip(jax.tree.leaves(loaded), jax.tree.leaves(variables)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    x = _images(4, 32, seed=3)
    np.testing.assert_array_equal(
        np.asarray(embed_jit(loaded, x)), np.asarray(embed_jit(variables, x))
    )

    with pytest.raises(FileExistsError, match="overwrite=True"):
        save_encoder(path, variables, CFG)
    bumped = jax.tree.map(lambda a: a + 1.0, variables)
    save_encoder(path, bumped, CFG, overwrite=True)
    again, _ = load_encoder(path)
    np.testing.assert_array_equal(
        np.asarray(again["params"]["head"]["bias"]),
        np.asarray(variables["params"]["head"]["bias"]) + 1.0,
    )

    other = tmp_path / "not_an_encoder"
    other.mkdir()
    (other / "notes.txt").write_text("user data")
    with pytest.raises(FileExistsError, match="not an ag2jax encoder"):
        save_encoder(other, variables, CFG, overwrite=True)
    assert (other / "notes.txt").read_text() == "user data"


def test_load_errors(tmp_path, variables):
    with pytest.raises(FileNotFoundError, match="no encoder artifact"):
        load_encoder(tmp_path / "missing")
    path = tmp_path / "enc"
    save_encoder(path, variables, CFG)
    meta = json.loads((path / "encoder_config.json").read_text())
    meta["config"]["depth"] = 34  # weights no longer match the declared architecture
    (path / "encoder_config.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match="does not match"):
        load_encoder(path)


def test_corrupt_artifacts_name_the_file(tmp_path, variables):
    """A truncated weights file or a broken config: one ValueError naming the file."""
    import shutil

    good = tmp_path / "good"
    save_encoder(good, variables, CFG)
    cut = tmp_path / "cut"
    shutil.copytree(good, cut)
    w = cut / "variables.msgpack"
    w.write_bytes(w.read_bytes()[: w.stat().st_size // 2])
    with pytest.raises(ValueError, match=r"variables\.msgpack: unreadable weights .*truncated"):
        load_encoder(cut)
    broken = tmp_path / "broken"
    shutil.copytree(good, broken)
    (broken / "encoder_config.json").write_text('{"format": ')
    with pytest.raises(ValueError, match=r"encoder_config\.json: not valid JSON"):
        load_encoder(broken)

"""The explicit-state PPO trainer (ag2jax.rl.trainer): epochs, checkpoint resume with the
Adam moments, two runs in one vmapped program, no host callback in the compiled epoch.

Tiny: 4 envs, 10-step episodes, unroll 5, 2 PPO iterations (2 episodes per env) an epoch,
so every epoch ends on an episode boundary (resume is then bit-identical). The proxy env's
step takes ~20 s to compile on CPU, so only the single-run epoch uses it; the run axis is
tested on a point-mass env (same info / metrics contract) that compiles in seconds."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from brax.envs.base import Env, State

from ag2jax import tasks
from ag2jax.config import load_config

SMALL = dict(
    reward="oracle",
    attach_hint=True,
    num_envs=4,
    unroll_length=5,
    batch_size=4,
    num_minibatches=2,
    num_updates_per_batch=2,
    num_timesteps=160,
    num_checkpoints=2,
    hidden_layers=[16, 16],
)


@pytest.fixture(scope="module")
def setup():
    from ag2jax.api import build_env
    from ag2jax.rl import trainer

    task = dataclasses.replace(tasks.get("pull_drawer"), episode_length=10)
    cfg = load_config(task, "cpu", SMALL)
    env = build_env(cfg)
    ppo = cfg.ppo
    assert ppo.updates_per_epoch == 2 and ppo.steps_per_epoch == 80
    s0 = trainer.init(env, ppo, seed=0)
    epoch = trainer.jit_epoch(env, ppo)
    s1, m1 = epoch(s0)
    s2, m2 = epoch(s1)
    return dict(env=env, cfg=ppo, epoch=epoch, s0=s0, s1=s1, s2=s2, m1=m1, m2=m2)


def _assert_same(a, b, atol=0.0):
    for (kp, x), y in zip(jax.tree_util.tree_leaves_with_path(a), jax.tree.leaves(b), strict=True):
        np.testing.assert_allclose(
            np.asarray(x), np.asarray(y), rtol=0, atol=atol, err_msg=jax.tree_util.keystr(kp)
        )


def test_epoch_trains_and_reports(setup):
    s0, s1, s2, m2 = setup["s0"], setup["s1"], setup["s2"], setup["m2"]
    assert int(s1.env_steps) == 80 and int(s2.env_steps) == 160
    assert int(s2.normalizer_params.count) == 160
    changed = jax.tree.map(lambda a, b: bool(np.any(a != b)), s0.params.policy, s2.params.policy)
    assert any(jax.tree.leaves(changed))
    assert int(s2.optimizer_state[1][0].count) == 2 * 2 * 2 * 2  # Adam steps of 2 epochs
    assert float(m2["episode/count"]) == 8  # 4 envs x 2 episodes of 10 steps
    assert float(m2["episode/length"]) == 10
    for k in ("episode/sum_reward", "episode/final_success", "training/total_loss"):
        assert np.isfinite(float(m2[k])), k
    assert 0.0 <= float(m2["episode/final_success"]) <= 1.0
    for x in jax.tree.leaves(s2):  # no weak types: the next epoch reuses the compiled one
        assert not getattr(x, "weak_type", False)


def test_resume_continues_bitwise(setup, tmp_path):
    from ag2jax.rl import trainer_checkpoint as ckpt

    path = tmp_path / "state.msgpack"
    ckpt.save(path, setup["s1"], setup["cfg"])
    assert ckpt.read_meta(path)["env_steps"] == 80
    restored = ckpt.resume(path, setup["env"], setup["cfg"], seed=5)
    assert restored.env_state is not None
    s2, _ = setup["epoch"](restored)
    _assert_same(s2.replace(env_state=None), setup["s2"].replace(env_state=None))

    bad = setup["s0"].replace(
        params=jax.tree.map(lambda x: x[..., :1], setup["s0"].params)
    )  # another network size
    with pytest.raises(ValueError, match="params.*this config's is"):
        ckpt.restore(path, bad)
    (tmp_path / "junk").write_bytes(b"\x80")
    with pytest.raises(ValueError, match="not an ag2jax.trainer/1 checkpoint"):
        ckpt.restore(tmp_path / "junk", setup["s0"])


class PointMass(Env):
    """Reach a random 2-D target: the ProxyEnv contract the training wrapper reads
    (``info['step']`` / ``['truncation']``, ``metrics['success']`` latched, done at T), and
    reward inputs as a task env's: a per-run target ``offset`` and a shared reward ``scale``."""

    episode_length = 10

    def __init__(self, offset=(0.0, 0.0), scale=1.0):
        self.offset, self.scale = jnp.asarray(offset, jnp.float32), jnp.asarray(scale, jnp.float32)

    def reward_inputs(self):
        return {"offset": self.offset}, {"scale": self.scale}

    def bind_reward(self, per_run, shared):
        return PointMass(per_run["offset"], shared["scale"])

    def structure(self):
        return ("PointMass",)

    @property
    def observation_size(self) -> int:
        return 5

    @property
    def action_size(self) -> int:
        return 2

    @property
    def backend(self) -> str:
        return "none"

    def _state(self, pos, goal, step, success, reward, done):
        obs = jnp.concatenate([pos, goal, (step / self.episode_length)[None]]).astype(jnp.float32)
        info = {"pos": pos, "goal": goal, "step": step, "success": success, "truncation": done}
        return State(None, obs, reward, done, {"success": success}, info)

    def reset(self, rng):
        goal = jax.random.uniform(rng, (2,), minval=-1.0, maxval=1.0) + self.offset
        z = jnp.zeros(())
        return self._state(jnp.zeros(2), goal, jnp.zeros((), jnp.int32), z, z, z)

    def step(self, state, action):
        i = state.info
        pos = i["pos"] + 0.2 * action
        dist = jnp.linalg.norm(pos - i["goal"])
        success = jnp.maximum(i["success"], (dist < 0.2).astype(jnp.float32))
        step = i["step"] + 1
        done = (step >= self.episode_length).astype(jnp.float32)
        return self._state(pos, i["goal"], step, success, -self.scale * dist, done)


def test_two_runs_share_one_vmapped_program(setup):
    from ag2jax.rl import trainer

    env, cfg = PointMass(), setup["cfg"]
    s0 = trainer.init(env, cfg, seed=0)
    single, _ = trainer.jit_epoch(env, cfg)(s0)
    runs = trainer.init_runs(env, cfg, [0, 1])
    out, m = trainer.jit_epoch(env, cfg, runs=True)(runs)
    assert m["episode/sum_reward"].shape == (2,) and np.all(np.isfinite(m["episode/sum_reward"]))
    assert np.all(m["episode/count"] == 8)
    # run 0 is the single-run epoch (vmap may reorder float sums)
    _assert_same(trainer.unstack(out, 0).params, single.params, atol=1e-5)
    _assert_same(trainer.unstack(out, 0).env_state.obs, single.env_state.obs, atol=1e-5)
    a, b = (trainer.unstack(out, i).params.policy for i in (0, 1))
    assert any(jax.tree.leaves(jax.tree.map(lambda x, y: bool(np.any(x != y)), a, b)))


def test_compiled_epoch_has_no_host_callback(setup):
    epoch = setup["epoch"]
    text = epoch.compiled.lower(setup["s0"], *epoch.own, epoch.hp).as_text()
    assert "callback" not in text.lower()


def test_runs_with_other_reward_inputs_share_one_program(setup):
    """Runs that differ only in their reward's inputs (a task's seeds, cameras, goals and
    encoder weights) run one compiled epoch, as single runs and as a vmapped pair, and each
    run trains on its own inputs (the template's never leak in)."""
    from ag2jax.rl import loop, trainer

    cfg = setup["cfg"]
    envs = [PointMass((0.0, 0.0)), PointMass((0.5, -0.5))]
    (template, epoch, _), second = (loop.programs(e, e, cfg) for e in envs)
    assert second[0] is template and second[1] is epoch
    inputs = [trainer.reward_inputs(e) for e in envs]
    singles = []
    for seed, inp in enumerate(inputs):
        singles.append(epoch(trainer.init(template, cfg, seed, inp), inp))
    assert epoch.compiled._cache_size() == 1  # two runs, one compile
    own, _ = trainer.jit_epoch(envs[1], cfg)(trainer.init(envs[1], cfg, 1))
    _assert_same(singles[1][0].params, own.params)  # = run 1 on a program of its own
    goals = [s.env_state.info["goal"] for s, _ in singles]
    assert float(jnp.abs(jnp.mean(goals[1] - goals[0]))) > 0.1  # other inputs, other task

    pair_in = (trainer.stack_inputs([i[0] for i in inputs]), inputs[0][1])
    pair = trainer.jit_epoch(template, cfg, runs=True)
    out, m = pair(trainer.init_runs(template, cfg, [0, 1], pair_in), pair_in)
    for i, (single, ms) in enumerate(singles):
        _assert_same(trainer.unstack(out, i).params, single.params, atol=1e-5)
        np.testing.assert_allclose(m["episode/sum_reward"][i], ms["episode/sum_reward"], rtol=1e-5)


def test_runs_with_other_hyper_parameters_share_one_program(setup):
    """Learning rate, discount, GAE lambda, entropy cost, clipping and reward scaling are an
    argument of the compiled epoch: a config that differs only in them gets the same
    program, which computes what a program with those values baked in as constants does."""
    from ag2jax.rl import hyper, loop, trainer

    cfg, env = setup["cfg"], PointMass()
    other = dataclasses.replace(
        cfg,
        learning_rate=3e-4,
        discounting=0.998,
        gae_lambda=0.9,
        entropy_cost=0.0,
        clipping_epsilon=0.3,
        reward_scaling=2.0,
    )
    (template, epoch, _), second = loop.programs(env, env, cfg), loop.programs(env, env, other)
    assert second[1] is epoch and hyper.program_config(other) == hyper.program_config(cfg)
    s0 = trainer.init(template, other, 0)
    shared, m = epoch(s0, None, hyper.values(other))
    base, _ = epoch(s0)  # the program's own (cfg's) values
    assert epoch.compiled._cache_size() == 1
    hp = hyper.values(other)  # closed over: constants of this program
    baked = jax.jit(lambda s, a, b: trainer.make_epoch(env, other)(s, a, b, hp))
    ref, m_ref = baked(s0, *trainer.reward_inputs(env))
    _assert_same(shared.params, ref.params, atol=1e-6)
    np.testing.assert_allclose(m["training/total_loss"], m_ref["training/total_loss"], rtol=1e-5)
    assert float(m["training/learning_rate"]) == pytest.approx(3e-4)
    a, b = base.params.policy, shared.params.policy
    assert any(jax.tree.leaves(jax.tree.map(lambda x, y: bool(np.any(x != y)), a, b)))


def test_loop_train_runs_gives_each_run_its_own_checkpoints(setup, tmp_path):
    """``loop.train_runs``: two runs in one vmapped program; each run's checkpoints hold its
    own whole state (single-run format, so ``train --resume`` continues it alone) and match
    the same run trained by itself."""
    from ag2jax.rl import loop, trainer_checkpoint

    cfg = setup["cfg"]
    envs = [PointMass((0.0, 0.0)), PointMass((0.5, -0.5))]
    dirs = [tmp_path / "a", tmp_path / "b"]
    seen = [[], []]
    _, params = loop.train_runs(
        envs,
        cfg,
        [0, 1],
        dirs,
        eval_env=PointMass(),
        on_evals=[lambda s, m, i=i: seen[i].append((s, m)) for i in range(2)],
    )
    _, alone = loop.train_run(envs[1], cfg, 1, tmp_path / "alone", eval_env=PointMass())
    _assert_same(params[1], alone, atol=1e-5)
    for i, d in enumerate(dirs):
        assert [s for s, _ in seen[i]] == [0, 80, 160]
        assert 0.0 <= seen[i][-1][1]["eval/episode_success"] <= 1.0
        meta = trainer_checkpoint.read_meta(loop.state_file(d / "checkpoints" / f"{160:012d}"))
        assert meta["env_steps"] == 160 and "training/sps" in meta["metrics"]
    assert seen[0][-1][1]["episode/sum_reward"] != seen[1][-1][1]["episode/sum_reward"]


def test_visual_reward_inputs_are_the_camera_and_goal(tmp_path):
    """A visual reward bound to another run's inputs (camera pose, goal embedding, encoder
    weights) computes that run's start similarity, in one compiled function for both runs;
    runs of other cameras and goals have one env structure. ``encoder_impl='folded'`` gives
    the reference encoder's similarity."""
    from ag2jax.api import build_env
    from ag2jax.eval import compiles
    from ag2jax.vision.encoder_artifact import load_encoder, save_encoder
    from ag2jax.vision.resnet import EncoderConfig, init_encoder

    ecfg = EncoderConfig(depth=18, embed_dim=16, dtype="float32")
    save_encoder(tmp_path / "enc", init_encoder(ecfg, jax.random.PRNGKey(0), 16), ecfg)
    encoder = load_encoder(tmp_path / "enc")
    over = {**SMALL, "reward": "shaped", "encoder": str(tmp_path / "enc"), "image_size": 16}
    front, left = (
        load_config("pull_drawer", "cpu", {**over, "camera": c}) for c in ("front", "left")
    )
    goal = np.random.default_rng(0).integers(0, 255, (16, 16, 3), dtype=np.uint8)
    env_f, env_l = build_env(front, encoder), build_env(left, encoder, goal)
    assert env_f.structure() == env_l.structure()
    beta = jax.jit(lambda p, s: env_f.bind_reward(p, s)._start_info0["beta"])
    left_inputs = env_l.reward_inputs()
    c0 = compiles.counts()
    b_left = float(beta(*left_inputs))
    # one program: the start frame's reward staged into it, not folded op by op beside it
    assert (compiles.counts() - c0).programs == 1
    b_front = float(beta(*env_f.reward_inputs()))
    assert beta._cache_size() == 1
    np.testing.assert_allclose(b_left, float(env_l._start_info0["beta"]), rtol=1e-5)
    assert abs(b_left - b_front) > 1e-4
    # the folded inference encoder (batch norm in the convolutions): same reward, f32 rounding
    env_fold = build_env(front.replace(encoder_impl="folded"), encoder)
    assert env_fold.structure() != env_f.structure()
    z_ref, z_fold = (np.asarray(e.reward_fn.z_goal) for e in (env_f, env_fold))
    assert np.linalg.norm(z_fold - z_ref) <= 1e-4 * np.linalg.norm(z_ref)  # the goal embedding


def test_policy_init_scale_scales_the_last_policy_layer_only(setup):
    """``ppo.policy_init_scale`` s: the initial policy's last layer (action mean and std
    logits) is s x brax's, every other layer and the value net unchanged; at s = 0.01 the
    deterministic action starts near 0 whatever the observation (no seed-dependent drift)."""
    from ag2jax.rl import networks, trainer

    env, cfg = setup["env"], setup["cfg"]
    one, small = (
        trainer.init(env, dataclasses.replace(cfg, policy_init_scale=s), seed=0).params
        for s in (1.0, 0.01)
    )
    assert set(one.policy["params"]) == {"hidden_0", "hidden_1", "hidden_2"}
    for name, layer in one.policy["params"].items():
        f = 0.01 if name == "hidden_2" else 1.0
        _assert_same(small.policy["params"][name], jax.tree.map(lambda x, f=f: x * f, layer), 1e-7)
    _assert_same(small.value, one.value)
    net = networks.make_network(trainer.training_env(env), cfg)
    obs = jax.random.normal(jax.random.PRNGKey(3), (64, env.observation_size)) * 3.0
    logits = net.policy_network.apply(setup["s0"].normalizer_params, small.policy, obs)
    mean = np.tanh(np.asarray(logits[:, : env.action_size]))
    big = net.policy_network.apply(setup["s0"].normalizer_params, one.policy, obs)
    big_mean = np.tanh(np.asarray(big[:, : env.action_size]))
    assert np.abs(mean).max() < 0.1 and np.abs(big_mean).max() > 0.5

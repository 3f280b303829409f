"""Every benchmark of the project in one unattended GPU session, under a time budget.

    python benchmarks/run_all.py --out $OUT --budget-minutes 25        # one GPU, all stages
    python benchmarks/run_all.py --out /tmp/ra --quick --stages throughput,retarget_table
    python benchmarks/run_all.py --list                                # the stages, in order

Stages, in the order they run (``--stages`` picks some, kept in this order):

    throughput            env steps/s, render frames/s per renderer variant (throughput.py)
    encoder               ResNet50 inference img/s, pretraining clips/s (encoder_throughput.py)
    train_throughput      visual PPO vs encoder alone vs oracle PPO (train_throughput.py)
    step_breakdown        physics / render / encoder ms per control step (step_breakdown.py)
    data                  demos + agent removal (``python -m ag2jax pretrain --data-only``)
    pretrain, pretrain_agent_aware, pretrain_vip     the three Table II encoders
    pretrain_in_domain    the ablation encoder on the in-domain demo set (its own demos and
                          agent removal: Table II before the out-of-domain demos)
    progress_consistency  Table II over the encoders that exist (progress_consistency.py;
                          the in-domain one labelled 'in-domain demos')
    success_table         Table I runs, --table-tasks x seeds x cameras (success_table.py)
    table1                the Ours / Ours (Proxy) cells of those runs into a cell store (table1.py)
    table3                few-shot imitation by AWR weighted by each encoder (table3.py)
    retarget_table        the success-table runs retargeted to the Panda (retarget_table.py)
    scaling               data-parallel scaling over the local GPUs (scaling.py)

Each writes into ``OUT/<stage>/`` (its files and ``stage.log``). A stage is skipped when its
estimate no longer fits the budget, and stopped when it overruns (rules: `ag2jax.eval.suite`);
``OUT/run_all.log`` logs every start, end and skip, ``OUT/summary.{md,csv,json}`` is the final
table and ``OUT/device.txt`` the card. ``--quick`` runs every stage at tiny size on the CPU backend.
A command limited to T minutes wants ``--budget-minutes`` about T - 1 (start-up, summary).

Demo data and pretrained encoders live in ``$AG2JAX_HOME`` (default ``.cache/ag2home``), not in
OUT: they are large, and a later session reuses them. The success table trains with the
pretrained encoder ("ours") or ``--encoder``; the renderer / PPO throughput stages time a
random-init ResNet50 (its weights do not change the cost).
"""

from __future__ import annotations

import argparse
import os
import pathlib
import sys
from collections.abc import Callable

from ag2jax.eval import bench
from ag2jax.eval.suite import Runner, Skip, Stage, device_info
from ag2jax.io import atomic_write_text
from ag2jax.pipeline import VARIANTS, default_paths  # Table II's encoders on the same demos

HERE = pathlib.Path(__file__).resolve().parent
PY = sys.executable

# name -> (estimate in s on one H100 at the sizes below, estimate with --quick on 2 CPU cores).
# An estimate is an upper bound of the time to a useful result, compile included; stages that
# grow with the budget (the success table) give the time of one run.
ESTIMATES = {
    "throughput": (150, 360),
    "encoder": (150, 360),
    "train_throughput": (400, 300),
    "step_breakdown": (150, 200),
    "data": (200, 600),
    "pretrain": (270, 300),
    "pretrain_agent_aware": (270, 300),
    "pretrain_vip": (270, 300),
    "pretrain_in_domain": (330, 420),
    "progress_consistency": (150, 300),
    "success_table": (180, 300),
    "table1": (180, 300),
    "table3": (240, 900),
    "retarget_table": (120, 200),
    "scaling": (200, 300),
}


def script(name: str, *args: object) -> list[str]:
    return [PY, "-u", str(HERE / f"{name}.py"), *map(str, args)]


def encoder_path(
    profile: str, variant: str = "ours", demo_set: str = "out_of_domain"
) -> pathlib.Path:
    """Where ``python -m ag2jax pretrain`` leaves the ``variant`` encoder of ``demo_set``
    (under $AG2JAX_HOME)."""
    return default_paths(profile, variant, demo_set=demo_set)["encoder"]


def build_stages(a: argparse.Namespace) -> list[Stage]:
    """The stages of one session (module docstring) for the parsed arguments."""
    q = a.quick
    prof = "cpu" if q else "gpu"
    cpu = {"JAX_PLATFORMS": "cpu"}
    env = cpu if q else {}

    def stage(name: str, commands: Callable, stage_env: dict[str, str] = env) -> Stage:
        return Stage(name, ESTIMATES[name][1 if q else 0], commands, stage_env)

    def sized(*full: object) -> tuple[object, ...]:
        """``--quick`` with --quick, else the session's sizes ``full``."""
        return ("--quick",) if q else full

    def bench_stage(name: str, file: str, *full: object, stage_env: dict[str, str] = env):
        return stage(name, lambda d: [script(file, *sized(*full), "--out", d)], stage_env)

    def pretrain(variant: str, demo_set: str = "out_of_domain") -> Stage:
        name = "pretrain" if variant == "ours" else f"pretrain_{variant}"
        cmd = ["-m", "ag2jax", "pretrain", "--profile", prof, "--variant", variant]
        if demo_set != "out_of_domain":  # demos, agent removal and pretraining of that set
            name = "pretrain_in_domain"
            cmd += ["--demo-set", demo_set, "--workers", 2 if q else 6]
        cmd += ["--steps", 20, "--max-minutes", 0.5] if q else ["--steps", 6000, "--max-minutes", 3]
        return stage(name, lambda d: [[PY, "-u", *map(str, cmd)]])

    def data(d: pathlib.Path) -> list[list[str]]:
        cmd = [PY, "-u", "-m", "ag2jax", "pretrain", "--profile", prof, "--data-only"]
        cmd += ["--workers", "2" if q else "6"]
        return [cmd, cmd + ["--variant", "agent_aware"]]  # 'vip' reuses the data of 'ours'

    def progress(d: pathlib.Path) -> list[list[str]]:
        have = [f"{v}={encoder_path(prof, v)}" for v in VARIANTS if encoder_path(prof, v).is_dir()]
        enc = ["--encoders", ",".join(have)] if have else []
        if (in_domain := encoder_path(prof, demo_set="in_domain")).is_dir():
            enc = ["--encoders", ",".join([*have, f"in_domain={in_domain}"])]
            enc.append("--allow-seen-families")  # its rows say 'in-domain' (the ablation)
        cache = a.out / "frames_cache"  # outside the stage folder: rendered once per machine
        size = sized("--resolution", 128, "--stride", 2)
        resume = ["--resume"] if (d / "progress_consistency.json").is_file() else []
        cmd = [*size, *enc, "--frames-cache", cache, "--out", d, *resume]  # a cut stage goes on
        return [script("progress_consistency", *cmd)]

    def success(d: pathlib.Path) -> list[list[str]]:
        enc = a.encoder or (encoder_path(prof) if encoder_path(prof).is_dir() else None)
        if enc is None and not q:  # --quick makes a random-init encoder itself
            raise Skip("no encoder: run the pretrain stage or pass --encoder")
        args = ["--tasks", a.table_tasks, "--seeds", a.table_seeds, "--cameras", a.table_cameras]
        args += ["--first-seed", a.table_first_seed]
        args += ["--profile", prof, "--out", d, "--runs", d / "runs"]
        args += ["--quick"] if q else ["--steps", a.table_steps, "--set", "num_checkpoints=6"]
        return [script("success_table", *args, *(["--encoder", enc] if enc else []))]

    def table1(d: pathlib.Path) -> list[list[str]]:
        if not (q or encoder_path(prof).is_dir()):
            raise Skip("no default encoder: run the pretrain stage")
        seeds = ",".join(str(a.table_first_seed + i) for i in range(a.table_seeds))
        args = ["--rows", "ours,ours_proxy", "--tasks", a.table_tasks, "--seeds", seeds]
        args += ["--cameras", a.table_cameras, "--store", d / "store", "--runs", d / "runs"]
        args += ["--out", d, "--resume"] if (d / "store").is_dir() else ["--out", d]
        args += ["--quick"] if q else ["--profile", prof, "--steps", a.table_steps]
        args += [] if q else ["--set", "num_checkpoints=6"]
        return [script("table1", *args)]

    def table3(d: pathlib.Path) -> list[list[str]]:
        missing = [v for v in VARIANTS if not encoder_path(prof, v).is_dir()]
        if missing and not q:
            raise Skip(f"no {', '.join(missing)} encoder: run the pretrain stages")
        resume = ["--resume"] if (d / "table3.json").is_file() else []  # a cut stage goes on
        return [script("table3", *sized("--profile", prof), "--out", d, *resume)]

    def retarget(d: pathlib.Path) -> list[list[str]]:
        if q:  # the --quick policies never reach the handle: retarget the scripted expert
            return [script("retarget_table", "--quick", "--out", d)]
        runs = a.out / "success_table" / "runs"
        if not any(runs.glob("**/proxy_trajectory.npz")):
            raise Skip(f"no proxy trajectories under {runs} (run the success_table stage)")
        return [script("retarget_table", "--runs", runs, "--out", d)]

    tp = ("--physics-envs", 2048, "--render-envs", 2048, "--resolutions", 128)
    enc_sizes = ("--resolutions", 128, "--dtypes", "bfloat16", "--repeats", 5)
    two_cpus = {**cpu, "XLA_FLAGS": "--xla_force_host_platform_device_count=2"}
    return [
        bench_stage("throughput", "throughput", *tp, "--steps", 30, "--repeats", 3),
        bench_stage("encoder", "encoder_throughput", *enc_sizes),
        bench_stage("train_throughput", "train_throughput", "--envs", "2048,4096"),
        bench_stage("step_breakdown", "step_breakdown", "--envs", 2048),
        # demos are rendered on the CPU backend by worker processes: no GPU memory per worker
        stage("data", data, cpu),
        *(pretrain(v) for v in VARIANTS),
        pretrain("ours", "in_domain"),
        stage("progress_consistency", progress),
        stage("success_table", success),
        stage("table1", table1),
        stage("table3", table3),
        stage("retarget_table", retarget, cpu),  # mink IK + MuJoCo replay: CPU only
        bench_stage("scaling", "scaling", stage_env=two_cpus if q else {}),
    ]


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    ap = bench.parser(__doc__)
    ap.add_argument("--budget-minutes", type=float, default=25.0, help="whole session (default 25)")
    ap.add_argument(
        "--stages", default=None, help=f"comma-separated subset of: {','.join(ESTIMATES)}"
    )
    ap.add_argument("--list", action="store_true", help="print the stages and their estimates")
    ap.add_argument("--encoder", default=None, help="success table: this encoder, no pretraining")
    ap.add_argument("--table-tasks", default="pull_drawer", help="success table tasks")
    ap.add_argument("--table-seeds", type=int, default=3)
    ap.add_argument("--table-first-seed", type=int, default=0)
    ap.add_argument("--table-cameras", default="front,left,right")
    ap.add_argument(
        "--table-steps",
        type=int,
        default=1_966_080,
        help="env steps per success-table run (default: the paper's 1.92M steps per task, "
        "rounded up to 6 epochs of 2 PPO updates of the GPU profile)",
    )
    bench.add_common_args(
        ap,
        quick_help="every stage at tiny size on the CPU backend (a smoke test, not results)",
        out_default=os.environ.get("OUT", ""),
    )
    a = ap.parse_args(argv)
    if not a.out and not a.list:
        ap.error("--out DIR is required (or set $OUT)")
    a.out = pathlib.Path(a.out or ".").resolve()
    chosen = a.stages.split(",") if a.stages else list(ESTIMATES)
    bad = sorted(set(chosen) - set(ESTIMATES))
    if bad:
        ap.error(f"unknown stage(s) {bad}; valid: {', '.join(ESTIMATES)}")
    a.stage_names = [s for s in ESTIMATES if s in chosen]
    return a


def main(argv: list[str] | None = None) -> int:
    a = parse_args(argv)
    # children inherit these; the compilation cache makes a second session's compiles cheap
    os.environ.setdefault("AG2JAX_HOME", str(HERE.parent / ".cache" / "ag2home"))
    os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", str(HERE.parent / ".cache" / "jax"))
    os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")
    os.environ["PYTHONUNBUFFERED"] = "1"
    stages = [st for st in build_stages(a) if st.name in a.stage_names]
    if a.list:
        for st in stages:
            print(f"{st.name:22s} ~{st.estimate_s:.0f}s")
        return 0
    runner = Runner(a.out, 60 * a.budget_minutes)
    info = device_info({"JAX_PLATFORMS": "cpu"} if a.quick else {})
    atomic_write_text(a.out / "device.txt", info + "\n")
    runner.log(f"device: {' | '.join(info.splitlines())}")
    runner.log(f"stages: {', '.join(st.name for st in stages)}; budget {a.budget_minutes} min")
    rows = runner.run(stages)
    print("\n" + (a.out / "summary.md").read_text())
    return 0 if all(r["status"] in ("ok", "skipped") for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())

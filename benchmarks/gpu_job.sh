#!/usr/bin/env bash
# One unattended GPU job for the `device` tool, phases as arguments, in order:
#   coldtrain   `ag2jax train --task pull_drawer --profile gpu` on an empty $AG2JAX_HOME (the
#               default encoder's demos, agent removal and pretraining, then the run), timed;
#               COLD_FLAGS adds train flags (COLD_FLAGS=--no-precompile: the A/B of the run's
#               programs compiled beside the encoder's pretraining); COLD_LIMIT (s) caps it;
#               COLD_STEPS (env steps, default 2293760: two PPO epochs, so that the encoder
#               always ends and the next phases get the call; 0: the profile's whole run)
#   coldnopre   the same with --no-precompile on its own empty home and compilation cache
#               (.cache/ag2home-coldnopre, .cache/jax-coldnopre): the A/B beside coldtrain in one call
#   coldxla     coldtrain again on its own empty home and cache with $COLD_XLA_FLAGS added to
#               XLA_FLAGS (default --xla_gpu_autotune_level=0: whether XLA's autotuning is what
#               the two compile waits of the cold start cost, and what the kernels then lose)
#   coldproc    coldtrain again on its own empty home and cache with --compile-process (the run's
#               programs compiled by a child process from the chain's start, read back from the
#               persistent cache, instead of on the chain's thread after the update's compile)
#   encoder     the reward encoder's inference img/s at 128 px (reference, folded, fp8 in
#               stages 3-4), with XLA's default autotuning and with it off, into $W/enc_autotune{4,0}
#   setup       demos + default encoder through benchmarks/run_all.py (if coldtrain did not)
#   throughput  renderer throughput now and at .cache/gpu/before (the tree before the mesh and
#               cylinder renderer), pull_drawer, alternated TP_ROUNDS times (default 2), then
#               the real kitchen (open_microwave)
#   table1      Table I cells (Ours, Ours (Proxy)) of $TASKS (default: the 18 new or rebuilt
#               tasks), front camera, seed 0, into the cell store .cache/t1/store (seeded from
#               benchmarks/results/table1 when absent), resumable
#   faithful10  the same rows on the fidelity issue's 10 tasks, front, seeds 0,1,2, one run at a
#               time (a task's seeds share its executable), into the same store, resumable
#   batchab     pull_drawer front seeds 0,1,2 one run at a time, then the 3 in one program
#               (`train_runs`), each into its own fresh store: seconds per run of each
#   stillab     benchmarks/still_frames.py: $STILL_TASKS (default pull_drawer) front / seed 0 at
#               the paper's 1,966,080 env steps on the cold start's encoder, every frame embedded
#               (still_frame_chunks=0) against still frames skipped ($STILL_CHUNKS, default "8"),
#               into $W/still: env steps/s, share embedded, success of each
#   tables23    on coldtrain's demos: the agent-aware, VIP and in-domain encoders (pretrained at
#               once, one process each; PRE_TOGETHER=0: one by one), then Table II (all tasks;
#               its expert frames carried from prepare, missing ones rendered by two processes
#               beside the pretraining) and Table III, through benchmarks/run_all.py (needs
#               coldtrain's encoder); T2=0: Table III only; T3_TASKS=a,b: Table III of those
#               tasks alone, in .cache/ra23/table3_a_b
#   dilation    ours with the agent mask dilated by $DILATE px at 128 px (default 2; the agent
#               removal's default is 5) on coldtrain's demos, in $AG2JAX_HOME/pretrain-gpu-dilate$DILATE,
#               then its Table II row (frames from tables23's cache) into $W/table2_dilate$DILATE:
#               the ablation of benchmarks/mask_coverage.py's finding (the dilation erases most of a
#               carried or turned object in the demos)
#   short       ours' recipe with $SHORT_STEPS updates (default 3000, the default encoder 6000) on
#               the cold start's demos and dataset, in $AG2JAX_HOME/pretrain-gpu-steps$SHORT_STEPS, its
#               Table II row into $W/table2_steps$SHORT_STEPS: what a shorter pretraining (the cold
#               start's largest stage) costs
#   trim        ours on the default dataset with each clip's still frames cut off
#               (`python -m ag2jax.data.static_trim`: much of a clip is still once the
#               hand is removed, `benchmarks/static_frames.py`), in $AG2JAX_HOME/pretrain-gpu-trim,
#               its Table II row into $W/table2_trim
#   oracle      ours on the same demos rendered without the hand (make-demos --hidden-copy: a
#               perfect agent removal, the bound of what a better removal can give), in
#               $AG2JAX_HOME/pretrain-gpu-oracle, its Table II row into $W/table2_oracle
#   near        ours and the agent-aware TCN (at once) on the default demos' clips with the
#               cameras drawn at arm's length (`make-demos --cameras near`: 0.35-0.9 m instead of
#               0.5-1.6 m), in $AG2JAX_HOME/near(-aa), their Table II rows into $W/table2_near:
#               whether demos in which small parts are visible close the gap on small-object tasks
#   seeds       ours and the agent-aware TCN pretrained again at each of $SEEDS (default "1 2";
#               each seed its own demos: `pretrain --seed` samples them and seeds the
#               pretraining), four processes at once (five with seed 0's agent-aware TCN when
#               tables23 has not made it), then one Table II of them with seed 0's into $W/table2_seeds: its "Over pretraining seeds"
#               table says whether the bar (ours ahead of the agent-aware TCN) holds beyond one seed
#   clips       the seeds phase's pair (ours, agent-aware) at each of $SEEDS (default "0 1 2") on
#               $CLIPS (default 1080, three times the default) demo clips per seed, six
#               pretrainings at once, in $AG2JAX_HOME/clips$CLIPS-s<seed>(-aa), one Table II into
#               $W/table2_clips$CLIPS: ours' spread over seeds comes from its demo sample (CPU,
#               thirty-first session), so whether more clips steady it at the paper's scale
#               (resumable: a cut pretraining resumes from its checkpoint on the next call)
#   lostobj     the six free-body tasks ($LOST_TASKS) with `--set end_lost_object=true` (a free
#               object leaving the scene ends the episode), front / seed 0 on the cold start's
#               encoder, into $W/lost_runs, their time to success into $W/lost_tts: against the
#               Table I cells of the same tasks (an image-distance reward scores an object thrown
#               out of view above its start: benchmarks/results, thirty-first session);
#               LOST_SET=proxy_force=50 runs them under a tenth of the code's push instead
#               (into $W/lost_runs_proxy_force_50: on the 'cpu' profile it keeps stack_cube's
#               cube within 0.3 m where the code's force throws it 92 m, thirty-third session)
# Here, first:  bash benchmarks/gpu_job.sh prepare   (the before-tree, as git is not on the device;
#               Table II's expert frames: long on a small CPU, resumable)
# On the device (carry .whl and .cache/gpu): <the install line of ../shared/tools/device-wheels.sh>;
#               LIMIT=560 bash benchmarks/gpu_job.sh coldtrain throughput
# Everything lands in $OUT/w and is packed to $OUT/results.tgz every 20 s; LIMIT (s) bounds it
# (a unit that started can outlast --budget-minutes: the table and tables23 phases are killed
# at LIMIT, and a killed Table I run resumes from its checkpoint on the next call).
set -u
if [ "${1:-}" = prepare ]; then
  rm -rf .cache/gpu/before && mkdir -p .cache/gpu/before
  git archive 4358e8b^ ag2jax | tar x -C .cache/gpu/before
  mkdir -p .cache/gpu/before/benchmarks && cp benchmarks/throughput.py .cache/gpu/before/benchmarks/
  # Table II's expert frames rendered here, carried in .cache/gpu: the device then only embeds
  # them instead of compiling a rollout per task (measured: benchmarks/results, 26th session)
  mkdir -p .cache/gpu/pc_frames
  for i in 0 1; do
    .venv/bin/python -u benchmarks/progress_consistency.py --frames-only --worker $i/2 --resolution 128 \
      --stride 2 --frames-cache .cache/gpu/pc_frames &
  done; wait
  # mujoco's viewer (the mujoco-studio wheel) is never imported by ag2jax: left out of the carry
  rm -fv .whl/mujoco_studio-*.whl
  exit
fi
T0=$(date +%s); LIMIT=${LIMIT:-575}
OUT=${OUT:-/tmp/out}; W=$OUT/w; mkdir -p $W
left() { echo $(( LIMIT - ($(date +%s) - T0) )); }
pack() {
  tar czf $OUT/.r.tgz --exclude=checkpoints --exclude=tb --exclude='*.mp4' --exclude=frames_cache \
    --exclude=demos -C $OUT w -C $PWD/.cache t1 ra23 2>/dev/null; mv -f $OUT/.r.tgz $OUT/results.tgz
}
( while true; do sleep 20; pack; done ) & PACKER=$!
# Table II's expert frames rendered by prepare, into the device's frame cache (kept if there)
seed_frames() { mkdir -p .cache/ra23/frames_cache; cp -n .cache/gpu/pc_frames/*.npz .cache/ra23/frames_cache/ 2>/dev/null; }
# table2_row NAME ENCODERS LINES: Table II of ENCODERS (name=dir,...) on those frames into
# $W/table2_NAME, its last LINES lines shown and appended to $W/NAME.log
table2_row() {
  seed_frames; timeout -k 5 $(( $(left) - 3 )) python3 -u benchmarks/progress_consistency.py --resolution 128 \
    --stride 2 --encoders $2 --frames-cache $PWD/.cache/ra23/frames_cache --out $W/table2_$1 2>&1 | tail -$3 | tee -a $W/$1.log
}
# pair S D FRAC WORKERS [CLIPS]: seed S's demos in D/demos (CLIPS of them if given, else the
# profile's), then ours in D and the agent-aware TCN in D-aa pretrained at once, 6000 updates
# within $M minutes, each on FRAC of the GPU's memory (the seeds and clips phases)
pair() {
  mkdir -p $2-aa; [ -e $2-aa/demos ] || ln -s $2/demos $2-aa/demos
  if [ -n "${5:-}" ] && [ ! -f $2/demos/demos.json ]; then
    python3 -u -m ag2jax make-demos --profile gpu --clips $5 --seed $1 --workers $4 --out $2/demos
  fi
  python3 -u -m ag2jax pretrain --profile gpu --seed $1 --out $2 --data-only --workers $4
  for v in ours agent_aware; do O=$2; [ $v = agent_aware ] && O=$2-aa
    XLA_PYTHON_CLIENT_MEM_FRACTION=$3 timeout -k 5 $(( $(left) - 100 )) python3 -u -m ag2jax pretrain \
      --profile gpu --variant $v --seed $1 --out $O --steps 6000 --workers $4 --max-minutes $M &
  done; wait
}
QUIET="pretrain\] step [0-9]*[1-9]00/\|make-demos\] [0-9]*/"  # progress lines left out of the logs
trap 'kill $PACKER; pack' EXIT
# trained DIR: the pretraining in DIR has its encoder and reached 6000 updates (its metrics' last step)
trained() { [ -f $1/encoder/encoder_config.json ] && tail -1 $1/metrics.csv 2>/dev/null | awk -F, '{exit !($1 >= 6000)}'; }
mkdir -p .cache/t1 .cache/ra23
# the store starts from the committed cells (a carried .cache/t1/store wins): stored cells are
# never trained again; merge $OUT's t1/store back with `table1.py --merge` afterwards
[ -d .cache/t1/store ] || cp -r benchmarks/results/table1 .cache/t1/store
(date -u; nvidia-smi -L; nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv;
 python3 -c "import jax; print(jax.__version__, jax.devices())"; git log -1 --format=%h 2>/dev/null) >> $W/device.txt 2>&1
export AG2JAX_HOME=$PWD/.cache/ag2home JAX_COMPILATION_CACHE_DIR=$PWD/.cache/jax JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS=0
ENC=$AG2JAX_HOME/pretrain-gpu/encoder
TEN=pull_drawer,push_drawer,open_door,close_door,press_button,pick_up_cube,open_slide_cabinet,close_slide_cabinet,turn_on_switch,turn_off_switch
NEW=open_microwave,stack_cube,open_dishwasher,turn_left_faucet,open_slide_cabinet,lift_lid,turn_on_switch,insert_peg,open_hinge_cabinet,close_dishwasher,move_kettle,pick_up_clutter,close_microwave,turn_right_faucet,close_slide_cabinet,close_hinge_cabinet,pick_up_kettle,turn_off_switch
for phase in "$@"; do
  echo "== $phase at $(( $(date +%s) - T0 )) s, $(left) s left" | tee -a $W/phases.txt
  case $phase in
  coldtrain)  # make train TASK=pull_drawer on a bare home: demos, removal, pretraining, the run
    if [ -d $ENC ]; then echo "encoder present: coldtrain skipped" | tee -a $W/phases.txt; continue; fi
    C0=$(date +%s); STEPS="--steps ${COLD_STEPS:-2293760}"; [ "${COLD_STEPS:-}" = 0 ] && STEPS=
    CL=$(( $(left) - 10 )); [ -n "${COLD_LIMIT:-}" ] && [ $COLD_LIMIT -lt $CL ] && CL=$COLD_LIMIT
    timeout $CL python3 -u -m ag2jax train --task pull_drawer --camera front --seed 0 \
      --profile gpu --out $W/cold_runs $STEPS ${COLD_FLAGS:-} 2>&1 | while IFS= read -r l; do echo "[$(( $(date +%s) - C0 ))s] $l"; done \
      | tee $W/coldtrain.log | grep -v "make-demos\] [0-9]*/" ;;
  coldnopre|coldxla|coldproc)  # coldtrain's A/Bs, each on its own empty home and compilation cache
    if [ $(left) -lt 200 ]; then echo "$phase skipped: $(left) s left" | tee -a $W/phases.txt; continue; fi
    C0=$(date +%s); CL=$(( $(left) - 10 )); [ -n "${COLD_LIMIT:-}" ] && [ $COLD_LIMIT -lt $CL ] && CL=$COLD_LIMIT
    F=--no-precompile; X=${XLA_FLAGS:-}
    [ $phase = coldxla ] && { F="--steps ${COLD_STEPS:-2293760}"; X="$X ${COLD_XLA_FLAGS:---xla_gpu_autotune_level=0}"; }
    [ $phase = coldproc ] && F="--steps ${COLD_STEPS:-2293760} --compile-process"
    XLA_FLAGS="$X" AG2JAX_HOME=$PWD/.cache/ag2home-$phase JAX_COMPILATION_CACHE_DIR=$PWD/.cache/jax-$phase timeout $CL \
      python3 -u -m ag2jax train --task pull_drawer --camera front --seed 0 --profile gpu \
      --out $W/${phase}_runs $F 2>&1 | while IFS= read -r l; do echo "[$(( $(date +%s) - C0 ))s] $l"; done \
      | tee $W/$phase.log | grep -v "make-demos\] [0-9]*/" ;;
  encoder)  # inference img/s at 128 px, bf16, batch 2048: reference, folded, fp8 (stages 34),
    # with XLA's autotuning (its fp8 compile never ended in 230 s) and again without it
    for a in 4 0; do
      [ $(left) -lt 120 ] && { echo "encoder autotune $a skipped" | tee -a $W/phases.txt; continue; }
      XLA_FLAGS="${XLA_FLAGS:-} --xla_gpu_autotune_level=$a" timeout -k 5 $(( $(left) < 300 ? $(left) - 10 : 290 )) \
        python3 -u benchmarks/encoder_throughput.py --resolutions 128 --dtypes bfloat16 --batch 2048 \
        --paths reference,folded,fp8 --fp8-stages 34 --skip-pretrain --out $W/enc_autotune$a 2>&1 \
        | grep -v cuda_timer | tee $W/enc_autotune$a.log
    done ;;
  setup)
    if [ -d $ENC ]; then echo "encoder present" | tee -a $W/phases.txt;
    elif [ $(left) -lt 300 ]; then echo "setup skipped: $(left) s left" | tee -a $W/phases.txt; else
      python3 -u benchmarks/run_all.py --out $W/ra --stages data,pretrain \
        --budget-minutes $(python3 -c "print(($(left) - 20) / 60)") 2>&1 | tee $W/ra.log
    fi ;;
  throughput)
    # after / before alternated ${TP_ROUNDS:-2} times (ABAB): the spread of one tree's rounds is
    # the run-to-run variation the before/after difference is read against
    for r in $(seq ${TP_ROUNDS:-2}); do
      [ $(left) -lt 150 ] && { echo "throughput round $r skipped" | tee -a $W/phases.txt; break; }
      timeout 110 python3 -u benchmarks/throughput.py --task pull_drawer --physics-envs 2048 --render-envs 2048,4096 \
        --resolutions 128 --variants fused --steps 50 --repeats 5 --out $W/tp_after_r$r 2>&1 | tee $W/tp_after_r$r.log
      (cd .cache/gpu/before && PYTHONPATH=$PWD:$PYTHONPATH timeout 110 python3 -u benchmarks/throughput.py --task pull_drawer \
        --physics-envs 2048 --render-envs 2048,4096 --resolutions 128 --variants fused --steps 50 --repeats 5 \
        --out $W/tp_before_r$r) 2>&1 | tee $W/tp_before_r$r.log
    done
    [ $(left) -lt 60 ] && { echo "kitchen throughput skipped" | tee -a $W/phases.txt; continue; }
    timeout $(( $(left) < 150 ? $(left) : 150 )) python3 -u benchmarks/throughput.py --task open_microwave --physics-envs 2048 --render-envs 2048,4096 \
      --resolutions 128 --variants fused --steps 50 --repeats 5 --out $W/tp_kitchen 2>&1 | tee $W/tp_kitchen.log ;;
  table1)
    if [ ! -d $ENC ] || [ $(left) -lt 120 ]; then echo "table1 skipped" | tee -a $W/phases.txt; continue; fi
    B=$(python3 -c "print(max(0.5, ($(left) - 15) / 60))")
    timeout -k 5 $(( $(left) - 3 )) python3 -u benchmarks/table1.py --rows ours,ours_proxy --tasks ${TASKS:-$NEW} --cameras front --seeds 0 \
      --steps 1966080 --store .cache/t1/store --runs .cache/t1/runs --out $W/t1 --resume \
      --budget-minutes $B 2>&1 | tee -a $W/t1.log ;;
  faithful10)
    if [ ! -d $ENC ] || [ $(left) -lt 150 ]; then echo "faithful10 skipped" | tee -a $W/phases.txt; continue; fi
    timeout -k 5 $(( $(left) - 3 )) python3 -u benchmarks/table1.py --rows ours,ours_proxy --tasks $TEN --cameras front --seeds 0,1,2 \
      --steps 1966080 --store .cache/t1/store --runs .cache/t1/runs --out $W/t10 --resume \
      --budget-minutes $(python3 -c "print(max(0.5, ($(left) - 15) / 60))") 2>&1 | tee -a $W/t10.log ;;
  batchab)
    if [ ! -d $ENC ] || [ $(left) -lt 240 ]; then echo "batchab skipped" | tee -a $W/phases.txt; continue; fi
    for k in 1 3; do
      rm -rf .cache/ab$k; python3 -u benchmarks/table1.py --rows ours,ours_proxy --tasks pull_drawer \
        --cameras front --seeds 0,1,2 --steps 1966080 --store .cache/ab$k/store --runs .cache/ab$k/runs \
        --out $W/ab$k --batch-runs $k --no-encoder-bound 2>&1 | tee $W/ab$k.log
    done ;;
  dilation|oracle|short|trim)  # ablations of ours' encoder, each its own encoder and Table II row
    ST=6000; case $phase in dilation) N=dilate${DILATE:-2};; oracle) N=oracle;; trim) N=trim;;
      short) ST=${SHORT_STEPS:-3000}; N=steps$ST;; esac
    DD=$AG2JAX_HOME/pretrain-gpu-$N; LOG=$W/$N.log
    if [ ! -d $AG2JAX_HOME/demos-gpu ] || [ $(left) -lt 200 ]; then echo "$phase skipped" | tee -a $W/phases.txt; continue; fi
    mkdir -p $DD
    if [ $phase = trim ]; then  # the default encoder's dataset, its clips' still frames cut off
      [ -e $DD/demos ] || ln -s $AG2JAX_HOME/demos-gpu $DD/demos
      [ -f $DD/agent_removed/manifest.json ] || python3 -u -m ag2jax.data.static_trim \
        --data $AG2JAX_HOME/pretrain-gpu/agent_removed --out $DD/agent_removed 2>&1 | tee $LOG
    elif [ $phase = short ]; then  # the default encoder's demos and dataset, fewer updates
      [ -e $DD/demos ] || ln -s $AG2JAX_HOME/demos-gpu $DD/demos
      [ -e $DD/agent_removed ] || ln -s $AG2JAX_HOME/pretrain-gpu/agent_removed $DD/agent_removed
    elif [ $phase = dilation ]; then
      [ -e $DD/demos ] || ln -s $AG2JAX_HOME/demos-gpu $DD/demos
      [ -f $DD/agent_removed/manifest.json ] || python3 -u -m ag2jax preprocess --videos $DD/demos/videos \
        --masks $DD/demos/masks --out $DD/agent_removed --resolution 128 --dilate ${DILATE:-2} --workers 6 2>&1 | tail -3 | tee $LOG
    else  # the default demos again (same seed: the same clips), each also rendered without the hand
      [ -f $DD/demos/demos.json ] || { rm -rf $DD/demos; python3 -u -m ag2jax make-demos --profile gpu --seed 0 --workers 6 \
        --hidden-copy --out $DD/demos 2>&1 | grep -v "make-demos\] [0-9]*/" | tee $LOG; }
      [ -f $DD/agent_removed/manifest.json ] || python3 -u -m ag2jax preprocess --videos $DD/demos/hidden \
        --masks none --out $DD/agent_removed --resolution 128 --workers 6 2>&1 | tail -3 | tee -a $LOG
    fi
    timeout -k 5 $(( $(left) - 40 )) python3 -u -m ag2jax pretrain --profile gpu --out $DD --steps $ST \
      2>&1 | grep -v "pretrain\] step [0-9]*[1-9]00/" | tee -a $LOG
    [ -f $DD/encoder/encoder_config.json ] && table2_row $N ours_$N=$DD/encoder 12 ;;
  near)  # ours and the agent-aware TCN on demos seen from near cameras (make-demos --cameras near)
    if [ ! -d $ENC ] || [ $(left) -lt 300 ]; then echo "near skipped" | tee -a $W/phases.txt; continue; fi
    D=$AG2JAX_HOME/near; mkdir -p $D-aa; [ -e $D-aa/demos ] || ln -s $D/demos $D-aa/demos
    M=$(python3 -c "print(max(1.0, ($(left) - 120) / 60))")
    [ -f $D/demos/demos.json ] || { rm -rf $D/demos; python3 -u -m ag2jax make-demos --profile gpu --seed 0 \
      --workers 6 --cameras near --out $D/demos 2>&1 | grep -v "make-demos\] [0-9]*/" | tee $W/near.log; }
    for v in ours agent_aware; do O=$D; [ $v = agent_aware ] && O=$D-aa
      XLA_PYTHON_CLIENT_MEM_FRACTION=0.3 timeout -k 5 $(( $(left) - 80 )) python3 -u -m ag2jax pretrain \
        --profile gpu --variant $v --out $O --steps 6000 --workers 6 --max-minutes $M 2>&1 \
        | grep -v "pretrain\] step [0-9]*[1-9]00/" >> $W/near_$v.log &
    done; wait; grep -h "step 6000/6000\|time budget\|rror" $W/near_*.log | tail -4
    E=; [ -f $D/encoder/encoder_config.json ] && E=ours_near=$D/encoder
    [ -f $D-aa/encoder/encoder_config.json ] && E=${E:+$E,}agent_aware_near=$D-aa/encoder
    [ -n "$E" ] && table2_row near $E 12 ;;
  seeds)  # Table II over pretraining seeds: ours and the agent-aware TCN again at $SEEDS
    if [ ! -d $ENC ] || [ $(left) -lt 300 ]; then echo "seeds skipped" | tee -a $W/phases.txt; continue; fi
    M=$(python3 -c "print(max(1.0, ($(left) - 150) / 60))"); PIDS=; A=$AG2JAX_HOME/pretrain-gpu-agent_aware/encoder
    if [ ! -f $A/encoder_config.json ]; then  # seed 0's agent-aware TCN (tables23's), beside the others
      XLA_PYTHON_CLIENT_MEM_FRACTION=0.15 timeout -k 5 $(( $(left) - 100 )) python3 -u -m ag2jax pretrain --profile gpu \
        --variant agent_aware --steps 6000 --workers 6 --max-minutes $M 2>&1 | grep -v "pretrain\] step [0-9]*[1-9]00/" > $W/seed0_aa.log &
      PIDS=$!
    fi
    for S in ${SEEDS:-1 2}; do  # each seed its own demos (--seed samples them and seeds the pretraining)
      pair $S $AG2JAX_HOME/seed$S 0.15 6 2>&1 | grep -v "$QUIET" > $W/seed$S.log &
      PIDS="$PIDS $!"
    done; wait $PIDS; grep -h "step 6000/6000\|time budget\|rror" $W/seed*.log | tail -8
    # a pretraining cut by its time budget writes its encoder at the step reached: Table II
    # waits until every one has all 6000 updates (the next call resumes the cut ones)
    E=ours=$ENC; CUT=; trained ${A%/encoder} && E=$E,agent_aware=$A || CUT="$CUT seed0-aa"
    for S in ${SEEDS:-1 2}; do D=$AG2JAX_HOME/seed$S
      trained $D && E=$E,ours@s$S=$D/encoder || CUT="$CUT seed$S"
      trained $D-aa && E=$E,agent_aware@s$S=$D-aa/encoder || CUT="$CUT seed$S-aa"
    done
    if [ -n "$CUT" ]; then echo "seeds: Table II waits, not at 6000 updates yet:$CUT" | tee -a $W/phases.txt
    else table2_row seeds $E 22; fi ;;
  clips)  # ours and the agent-aware TCN at $SEEDS (default "0 1 2") on $CLIPS demo clips per seed
    N=${CLIPS:-1080}; if [ $(left) -lt 300 ]; then echo "clips skipped" | tee -a $W/phases.txt; continue; fi
    M=$(python3 -c "print(max(1.0, ($(left) - 150) / 60))"); PIDS=
    for S in ${SEEDS:-0 1 2}; do
      pair $S $AG2JAX_HOME/clips$N-s$S 0.14 5 $N 2>&1 | grep -v "$QUIET" > $W/clips$N-s$S.log &
      PIDS="$PIDS $!"
    done; wait $PIDS; grep -h "step 6000/6000\|time budget\|rror" $W/clips$N-s*.log | tail -8
    E=; CUT=; for S in ${SEEDS:-0 1 2}; do D=$AG2JAX_HOME/clips$N-s$S
      trained $D && E=$E,ours@s$S=$D/encoder || CUT="$CUT s$S"
      trained $D-aa && E=$E,agent_aware@s$S=$D-aa/encoder || CUT="$CUT s$S-aa"
    done
    if [ -n "$CUT" ]; then echo "clips: Table II waits, not at 6000 updates yet:$CUT" | tee -a $W/phases.txt
    else table2_row clips$N ${E#,} 22; fi ;;
  lostobj)  # the free-body tasks with $LOST_SET (default end_lost_object=true), front / seed 0,
    # the cold start's encoder, into $W/lost_runs (another LOST_SET: $W/lost_runs_<its letters>)
    if [ ! -d $ENC ]; then echo "lostobj skipped: no encoder" | tee -a $W/phases.txt; continue; fi
    LS=${LOST_SET:-end_lost_object=true}; LD=$W/lost_runs; LT=$W/lost_tts
    [ -n "${LOST_SET:-}" ] && { LD=${LD}_${LS//[^a-z0-9]/_}; LT=${LT}_${LS//[^a-z0-9]/_}; }
    for T in ${LOST_TASKS:-pick_up_cube move_kettle pick_up_clutter stack_cube insert_peg pick_up_kettle}; do
      [ -f $LD/$T-front-s0-shaped/summary.json ] && continue
      [ $(left) -lt 150 ] && { echo "lostobj: $T skipped, $(left) s left" | tee -a $W/phases.txt; continue; }
      timeout -k 5 $(( $(left) - 10 )) python3 -u -m ag2jax train --task $T --camera front --seed 0 --profile gpu \
        --encoder $ENC --set $LS --out $LD 2>&1 | grep -v "^\[ *[0-9]*/" | tee -a $W/lostobj.log | tail -3
    done
    python3 benchmarks/time_to_success.py $LD --out $LT 2>&1 | tail -9 ;;
  stillab)  # every frame embedded against still frames skipped, same task, seed and encoder
    if [ ! -d $ENC ] || [ $(left) -lt 150 ]; then echo "stillab skipped" | tee -a $W/phases.txt; continue; fi
    K=0; for k in ${STILL_CHUNKS:-8}; do K=$K,$k; done
    timeout -k 5 $(( $(left) - 3 )) python3 -u benchmarks/still_frames.py --profile gpu --encoder $ENC \
      --tasks ${STILL_TASKS:-pull_drawer} --chunks $K --steps 1966080 --out $W/still 2>&1 \
      | grep -v "^\[ *[0-9]*/" | tee -a $W/still.log | tail -8 ;;
  tables23)  # in .cache/ra23, kept on a warm machine: a later call goes on where one stopped
    if [ ! -d $ENC ] || [ $(left) -lt 240 ]; then echo "tables23 skipped" | tee -a $W/phases.txt; continue; fi
    # run_all's data and pretraining stages only for encoders still missing (each stage that
    # finds its encoder done still costs 10-13 s of start-up)
    # T2=0: no Table II (nor its in-domain encoder), Table III only
    BASE="agent_aware vip"; [ "${T2:-1}" = 1 ] && BASE="$BASE in-domain"
    ST=; for v in $BASE; do
      [ -f $AG2JAX_HOME/pretrain-gpu-$v/encoder/encoder_config.json ] || ST=$ST,pretrain_${v/-/_}
    done; [ -n "$ST" ] && ST=data$ST; PRE=$ST
    # Table II until complete with every encoder (the in-domain one is the last made); its
    # expert frames render on two processes beside the pretraining stages (GPU memory split)
    PC=.cache/ra23/progress_consistency/progress_consistency.json
    if [ "${T2:-1}" = 1 ] && ! { grep -qs '"complete": true' $PC && grep -qs '"in_domain"' $PC; }; then
      ST=${ST:+$ST,}progress_consistency; mkdir -p $W/frames; seed_frames
      for i in 0 1; do
        XLA_PYTHON_CLIENT_MEM_FRACTION=0.1 timeout -k 5 $(( $(left) - 3 )) python3 -u benchmarks/progress_consistency.py \
          --frames-only --worker $i/2 --resolution 128 --stride 2 --frames-cache $PWD/.cache/ra23/frames_cache \
          >> $W/frames/worker$i.log 2>&1 &
      done
    fi
    # the three baseline encoders pretrain at once, one process each (PRE_TOGETHER=0: one by one,
    # in run_all's stages): a ResNet50 update of 64 clips leaves most of the GPU idle. A run
    # that is cut resumes from its checkpoint; run_all's stages then find them finished.
    if [ "${PRE_TOGETHER:-1}" = 1 ] && [ -n "$PRE" ] && [ $(left) -gt 150 ]; then
      P0=$(date +%s); PIDS=
      for v in ${BASE/in-domain/in_domain}; do
        A="--variant $v"; [ $v = in_domain ] && A="--variant ours --demo-set in_domain"
        XLA_PYTHON_CLIENT_MEM_FRACTION=0.18 timeout -k 5 $(( $(left) - 3 )) python3 -u -m ag2jax pretrain \
          --profile gpu $A --workers 6 --steps 6000 --max-minutes 6 >> $W/pre_$v.log 2>&1 & PIDS="$PIDS $!"
      done
      wait $PIDS
      echo "baseline encoders pretrained together: $(( $(date +%s) - P0 )) s" | tee -a $W/phases.txt
      grep -h "step 6000/6000\|time budget\|already finished\|rror" $W/pre_*.log | tail -6
    fi
    # T3_TASKS=a,b: Table III of those tasks only, its own table (these encoders' training),
    # after run_all's other stages
    T3=table3; [ -n "${T3_TASKS:-}" ] && T3=
    ST=${ST:+$ST${T3:+,}}$T3
    [ -n "$ST" ] && XLA_PYTHON_CLIENT_MEM_FRACTION=0.7 timeout -k 5 $(( $(left) - 3 )) python3 -u benchmarks/run_all.py \
      --out $PWD/.cache/ra23 --stages $ST \
      --budget-minutes $(python3 -c "print(($(left) - 20) / 60)") 2>&1 | tee -a $W/ra23.log
    if [ -n "${T3_TASKS:-}" ] && [ $(left) -gt 60 ]; then
      D3=.cache/ra23/table3_${T3_TASKS//,/_}; R3=; [ -f $D3/table3.json ] && R3=--resume
      timeout -k 5 $(( $(left) - 3 )) python3 -u benchmarks/table3.py --profile gpu --tasks $T3_TASKS \
        --out $D3 $R3 2>&1 | grep -v cuda_timer | tee -a $W/t3.log
    fi ;;
  esac
done
echo "== done at $(( $(date +%s) - T0 )) s" | tee -a $W/phases.txt

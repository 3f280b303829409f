"""Retargeting proxy skills to a Franka Panda (paper: "Robot-Specific Action Retargeting").

trajectory  ProxyTrajectory, record_proxy_trajectory, trajectory_from_states (-> npz)
grasp       parallel grasp from the handle box or round bar (approach, closing axis, width)
hand        the grasp at an object state (from the front, or from above for free bodies)
ik          FrankaIK (mink FrameTask + PostureTask, limits, DAQP), UnreachableTarget
retime      a joint path retimed to the joint speed limits (retime_plan)
retarget    plan (6D grasp-site targets) + solve (joint trajectory) = retarget; base placement
replay      MuJoCo replay with position servos, weld at closure, latched success
run         run_retarget(RUN_DIR): retarget + replay + render, files in RUN_DIR/retarget/
hooks       after_train: save the trained policy's proxy trajectory (and retarget it)
apart       retarget_apart: a saved run retargeted by a child process (Table I, beside training)

Elsewhere: the Panda model with primitive colliders in a task scene is `ag2jax.scenes.panda`;
the native-action ablation ("w/o Act.Repr.") is `ag2jax.envs.franka.FrankaEnv`; the command
``python -m ag2jax retarget RUN_DIR`` is `ag2jax.cli.retarget`.
"""

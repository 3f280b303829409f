"""Retargeting proxy skills to a Franka Panda (paper: "Robot-Specific Action Retargeting").

trajectory  ProxyTrajectory, record_proxy_trajectory, expert_trajectory   (proxy rollout -> npz)
robot       the FrankaKitchen Panda with primitive colliders in a task scene, base placement
grasp       parallel grasp from the handle box (approach, closing axis, width, pre-grasp)
ik          FrankaIK (mink FrameTask + PostureTask, limits, DAQP), UnreachableTarget
retarget    plan (6D grasp-site targets) + solve (joint trajectory) = retarget
replay      MuJoCo replay with position servos, weld at closure, latched success
robot_env   FrankaEnv: the native-action ablation ("w/o Act.Repr.") in MJX
cli         ``python -m ag2jax retarget RUN_DIR``;  hooks: after_train for ag2jax.train
"""

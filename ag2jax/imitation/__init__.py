"""Few-shot imitation on the native Franka (paper Table III, in simulation).

plan        the nominal demonstration: a scripted task-space path, retargeted by mink IK
script      noisy, partly failing schedules around it (pauses, detours, give-ups, misses)
robot       the FrankaEnv as the experiments see it: robot camera, proprioception, starts
demos       the demonstration dataset (rollouts, npz) and the recorder shared with evaluation
features    the frozen encoders (roles: ours, agent-aware, VIP, random-init) and their views
policy      features + proprioception -> action MLP
awr         goal-similarity advantages, AWR weights, AWR / BC losses and training
evaluate    closed-loop successes out of K episodes
tasks       the four paper tasks' simulated analogs
experiment  the grid: per task, encoder and seed, train and evaluate
report      markdown and plot beside the paper's numbers

``benchmarks/table3.py`` is the command line.
"""

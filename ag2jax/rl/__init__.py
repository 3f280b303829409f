"""Goal-conditioned RL: visual reward, brax PPO glue, training configs."""

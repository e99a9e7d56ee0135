# The motion tracker's second stage: track_cpu with the exploration noise lowered, continued
# from a track_cpu checkpoint in a run folder seeded with it (python -m hoi_agents.train
# --resume RUN sets the fixed sigma to this file's). Measured on the shipped tracker: at
# 5.73 M steps with sigma 0.135 the mean episode had flattened at ~60 steps; sigma 0.082 took
# it to ~80 at once and ~87 by 7.58 M. The lr follows sigma (KL per update ~ (d mu / sigma)^2):
# at 3e-5 the KL per update doubled to 0.14 (clip fraction 0.45), at 1.5e-5 it is 0.055.
name: track_cpu_fine
kind: body
env: {id: "hoi_envs:BodyTracking-v0", n_envs: 16, n_workers: 2}
ppo:
  n_steps: 128
  batch_size: 512
  n_epochs: 5
  learning_rate: 1.5e-5
  gamma: 0.95
  log_std_init: -2.5
  pi_net_arch: [512, 256]
  vf_net_arch: [512, 256]
policy: {action_head_gain: 0.1}
latent: {dim: 1, steps_max: 30}
disc: {hidden: [16, 16, 16]}
rewards: {task: 1.0, task_reward_only: true}
total_steps: 20000000
best_metric: rollout/ep_len_mean

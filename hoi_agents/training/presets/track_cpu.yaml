# The motion tracker (BodyTracking-v0) on the library's goal-directed walks and default body
# clips (its default reference set): the first stage of the tracking-first route to a walking
# body prior (the tracker then teaches the latent body prior, preset body_walk_cpu). Plain
# PPO on the imitation reward: no discriminator, no encoder (the run's 1-d latent is an
# unused input the trainers' latent wrapper always appends).
name: track_cpu
kind: body
# 16 envs on two worker processes, one per core.
env: {id: "hoi_envs:BodyTracking-v0", n_envs: 16, n_workers: 2}
# 2k-sample updates; DeepMimic's discount 0.95 (its reward is per step, imitation is near
# term). A fixed sigma of 0.135 action units: 0.07 of a hinge's half range around the
# reference (residual_scale 0.5), DeepMimic's exploration scale on PD targets.
ppo:
  n_steps: 128
  batch_size: 512
  n_epochs: 5
  learning_rate: 3.0e-5
  gamma: 0.95
  log_std_init: -2.0
  pi_net_arch: [512, 256]
  vf_net_arch: [512, 256]
policy: {action_head_gain: 0.1}
latent: {dim: 1, steps_max: 30}
# The discriminator is not trained (task_reward_only) but stored in every checkpoint: a tiny
# one keeps the checkpoints small (the paper's 1024-1024-512 one is 7 MB with its optimiser).
disc: {hidden: [16, 16, 16]}
rewards: {task: 1.0, task_reward_only: true}
total_steps: 20000000
best_metric: rollout/ep_len_mean

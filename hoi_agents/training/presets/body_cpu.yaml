# Fits a 2-core CPU machine in under an hour (DESIGN §9: [256, 256] nets run at roughly
# 1,100 (humanoid) to 2,100 (hand) samples/s; lr 3e-5 and log_std -2 learned there).
name: body_cpu
kind: body
env: {id: "hoi_envs:BodyPrior-v0", kwargs: {init_qpos: library}, n_envs: 4, vec_env: dummy}
ppo:
  n_steps: 256
  batch_size: 512
  n_epochs: 5
  learning_rate: 3.0e-5
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  log_std_init: -2.0
  fixed_log_std: true
  pi_net_arch: [256, 256]
  vf_net_arch: [256, 256]
latent: {dim: 64, steps_min: 1, steps_max: 150}
disc:
  hidden: [256, 256, 128]
  learning_rate: 1.0e-4
  batch_size: 256
  minibatches: 8
  replay_capacity: 50000
  replay_keep_prob: 0.01
  cond_dim: 6
diversity: {weight: 0.01, batch_size: 256, minibatches: 2}
rewards: {task: 0.5, style: 0.5, enc: 0.5}
total_steps: 2500000
checkpoint_every: 100

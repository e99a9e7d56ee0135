latent:
  dim: 1
  steps_min: 1
  steps_max: 30
disc:
  hidden:
  - 1024
  - 1024
  - 512
  history_len: 1
  learning_rate: 2.0e-05
  enc_learning_rate: 2.0e-05
  mask_demo_constant: true
  grad_penalty: 5.0
  logit_reg: 0.01
  weight_decay: 0.0001
  enc_weight_decay: 0.0
  disc_coef: 5.0
  enc_coef: 5.0
  batch_size: 4096
  minibatches: 8
  replay_capacity: 200000
  replay_keep_prob: 0.01
  norm_clip: 5.0
  max_grad_norm: 1.0
  cond_dim: 0
  obs_key: disc_obs
  cond_key: enc_cond
rewards:
  task: 1.0
  style: 0.5
  enc: 0.5
  style_scale: 2.0
  enc_scale: 1.0
  task_reward_only: true
diversity:
  weight: 0.01
  target: 1.0
policy:
  normalize_obs: true
  obs_clip: 5.0
  latent_scale: 1.0
  latent_embed: []
  action_head_gain: 0.1
  bounds_coef: 10.0
  kl_adaptive_target: null
  lr_min: 1.0e-06
  lr_max: 0.001
  drive_bc_coef: 0.0
  drive_bc_key: drive_action
name: track_cpu_sigma
kind: body
env:
  id: hoi_envs:BodyTracking-v0
  kwargs: {}
  n_envs: 16
  vec_env: auto
  n_workers: 2
  backend: mujoco_batch
  teacher: null
ppo:
  n_steps: 128
  batch_size: 512
  n_epochs: 5
  learning_rate: 1.5e-05
  gamma: 0.95
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 1.0
  log_std_init: -2.5
  fixed_log_std: true
  pi_net_arch:
  - 512
  - 256
  vf_net_arch:
  - 512
  - 256
  target_kl: null
total_steps: 20000000
checkpoint_every: 50
best_metric: rollout/ep_len_mean
seed: 0
demo_source_factory: hoi_envs.motion:demo_source
device: cpu

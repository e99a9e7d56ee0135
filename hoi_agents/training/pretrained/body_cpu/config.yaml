name: body_cpu
kind: body
env:
  id: hoi_envs:BodyPrior-v0
  kwargs:
    init_qpos: library
  n_envs: 4
  vec_env: dummy
ppo:
  n_steps: 256
  batch_size: 512
  n_epochs: 5
  learning_rate: 3.0e-05
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 1.0
  log_std_init: -2.0
  fixed_log_std: true
  pi_net_arch:
  - 256
  - 256
  vf_net_arch:
  - 256
  - 256
  target_kl: null
latent:
  dim: 64
  steps_min: 1
  steps_max: 150
disc:
  hidden:
  - 256
  - 256
  - 128
  history_len: 1
  learning_rate: 0.0001
  grad_penalty: 5.0
  logit_reg: 0.01
  weight_decay: 0.0001
  enc_weight_decay: 0.0
  disc_coef: 5.0
  enc_coef: 5.0
  batch_size: 256
  minibatches: 8
  replay_capacity: 50000
  replay_keep_prob: 0.01
  norm_clip: 5.0
  max_grad_norm: 1.0
  cond_dim: 6
  obs_key: disc_obs
  cond_key: enc_cond
rewards:
  task: 0.5
  style: 0.5
  enc: 0.5
  style_scale: 2.0
  enc_scale: 1.0
  task_reward_only: false
diversity:
  weight: 0.01
  target: 1.0
  batch_size: 256
  minibatches: 2
total_steps: 2500000
checkpoint_every: 100
seed: 0
demo_source_factory: hoi_envs.motion:demo_source
device: cpu

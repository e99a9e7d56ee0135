name: hoi_cpu_curric
kind: hoi
env:
  id: hoi_envs:FullBodyGrasp-v0
  kwargs:
    init_distance:
    - 0.3
    - 0.45
    reach_start: 0.5
    reach_retreat:
    - 0.06
    - 0.25
    reference_reach: 0.05
  n_envs: 8
  vec_env: subproc
  n_workers: 1
task_reward:
  w_jerk: 1.0e-07
objects:
- box
- cylinder
- sphere
- mug_procedural
body_prior: priors/body.zip
hand_prior: priors/hand.zip
policy:
  action_mode: latent
  llc_steps: 2
  target_guidance: true
  task_weight: 1.0
  style_weight: 0.2
  style_body_weight: 0.5
  style_hand_weight: 0.5
  residual_joints:
  - spine1
  - spine2
  - spine3
  - right_collar
  - right_shoulder
  - right_elbow
  - right_wrist
  residual_scale: 1.0
  finger_blend: true
  finger_blend_squeeze: 0.0
stages:
  two_stage: true
  switch_steps: 1000000
  switch_grasp_rate: 0.5
  window: 100
ppo:
  n_steps: 128
  batch_size: 256
  n_epochs: 5
  learning_rate: 2.0e-05
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 1.0
  log_std_init: -1.6
  fixed_log_std: true
  pi_net_arch:
  - 256
  - 256
  vf_net_arch:
  - 256
  - 256
  target_kl: null
normalize_obs: true
obs_clip: 10.0
total_steps: 2500000
checkpoint_every: 20
init_from: ''
seed: 0
device: cpu

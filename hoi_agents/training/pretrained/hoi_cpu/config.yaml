name: s14ref1
kind: hoi
env:
  id: hoi_envs:FullBodyGrasp-v0
  kwargs:
    init_distance:
    - 0.3
    - 0.45
    reach_start: 0.3
    grasp_start: 0.2
    reach_retreat:
    - 0.06
    - 0.25
    reference_reach: 0.05
    terminate_on_drop: false
  n_envs: 8
  vec_env: multi
  n_workers: 2
task_reward:
  w_jerk: 1.0e-07
  trajectory_gate: carried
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
  - left_hip
  - right_hip
  - left_knee
  - right_knee
  - left_ankle
  - right_ankle
  residual_scale: 0.1
  residual_mode: hold
  residual_actions: false
  finger_blend: true
  finger_blend_squeeze: 0.0
  finger_blend_ramp_s: 1.2
  finger_blend_open: preshape
  wrist_control: true
  twist_joint_weights:
    spine1: 0.1
    spine2: 0.1
    spine3: 0.1
    left_hip: 1.0e-06
    right_hip: 1.0e-06
    left_knee: 1.0e-06
    right_knee: 1.0e-06
    left_ankle: 1.0e-06
    right_ankle: 1.0e-06
  wrist_speed: 0.3
  wrist_turn_speed: 1.0
  wrist_target: true
  twist_clamp: true
  controller_reference: true
  hold_limits: true
stages:
  two_stage: false
  switch_steps: 0
  switch_grasp_rate: 0.5
  window: 100
  fixed_share: 0.25
ppo:
  n_steps: 128
  batch_size: 256
  n_epochs: 5
  learning_rate: 1.0e-05
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 1.0
  log_std_init: -2.3
  fixed_log_std: true
  pi_net_arch:
  - 256
  - 256
  vf_net_arch:
  - 256
  - 256
  target_kl: 0.03
  log_std_held: -3.0
normalize_obs: true
obs_clip: 10.0
total_steps: 10240
checkpoint_every: 10
init_from: ''
init_hold_still: false
imitate_episodes: 1200
imitate_epochs: 30
imitate_noise: 0.0
imitate_dagger_episodes: 0
seed: 1
device: cpu

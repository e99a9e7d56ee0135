# body_cpu_reach_bc with a denser wrist reward (ours), the second stage of the shipped body
# prior: once the teacher term has the wrist move towards its targets (body_cpu_reach_bc, 0.92 M
# steps from the previous shipped prior: wrist-target distance reduced 8 % -> ~35 % per window),
# the paper's wrist reward is still 0 beyond ~15 cm (beta_h 0.005). beta_h 0.05 gives it a
# slope over the last ~0.4 m, and a task weight of 1 (body_cpu: 0.5) weighs it against style.
# (Alone, without the teacher, beta_h 0.05 or 0.1 did not move the wrist: PPO never got near.)
# Fine-tuned from the body_cpu_reach_bc run's 5.22 M-step checkpoint: mkdir -p R/checkpoints;
# cp that checkpoint to R/checkpoints/ckpt_000005222400.zip; this preset's resolved config
# (total_steps = 5222400 + N) as R/config.yaml; python -m hoi_agents.train --resume R.
name: body_cpu_reach_bc_dense
kind: body
env:
  id: "hoi_envs:BodyPrior-v0"
  kwargs:
    init_qpos: library
    pd_reference: standing
    external_drive: {share: 0.0, mode: wrist_target, track_gain: 0.3, track_spine_weight: 0.1,
                     report_actions: true}
    reward_config: {beta_h: 0.05}
  n_envs: 16
ppo:
  n_steps: 64
  batch_size: 512
  n_epochs: 5
  learning_rate: 3.0e-5
  pi_net_arch: [256, 256]
  vf_net_arch: [256, 256]
policy: {latent_scale: 4.0, action_head_gain: 0.1, drive_bc_coef: 5.0}
latent: {dim: 16, steps_max: 30}
disc:
  hidden: [256, 256, 128]
  learning_rate: 3.0e-5
  enc_learning_rate: 5.0e-5
  batch_size: 256
  replay_capacity: 50000
  cond_dim: 6
rewards: {task: 1.0}
total_steps: 2000000
checkpoint_every: 25
best_metric: rollout/ep_len_mean

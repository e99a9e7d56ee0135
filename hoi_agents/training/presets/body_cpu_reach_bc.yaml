# body_cpu with a teacher for the wrist reach (kickstarting, ours): PPO's reward alone moved the
# wrist towards its target by 8 % of the distance per window (a 10-20x denser wrist reward did
# not change that), while BodyPrior-v0's closed-loop reach (external_drive mode wrist_target:
# damped least squares of the right wrist, spine weight 0.1, gain 0.3) reduces it by 58 % when
# it drives the arm of the shipped prior. Here the drive drives nothing (share 0): it only
# reports, for every state the policy reaches, the spine and right-arm actions it would
# command (report_actions), and policy.drive_bc_coef adds coef x sum of the squared gaps
# between those and the policy's mean actions to every PPO minibatch's loss. The policy then
# learns the reach itself, on its own states (as DAgger), while the style, encoder and task
# rewards keep it balanced. Everything else as body_cpu.
# Fine-tuned from the shipped body_cpu checkpoint (4.30 M steps): mkdir -p R/checkpoints; cp
# hoi_agents/training/pretrained/body_cpu/checkpoint.zip R/checkpoints/ckpt_000004300800.zip;
# this preset's resolved config (total_steps = 4300800 + N) as R/config.yaml;
# python -m hoi_agents.train --resume R.
# Measured (0.92 M steps to 5.22 M, ~35 min: two workers for the first 0.44 M steps, then one
# beside another run): the teacher gap fell 0.42 -> 0.15; the report's 20 ten-second episodes
# from library starts, previous prior -> 5.22 M: upright 90 % -> 80 %, wrist-target distance
# reduced 8 % -> 33 % per window (40 selection episodes: 97.5 % / 38 %; zero action 30 % /
# -6 %), alignment 0.70 -> 0.54. Coefficient 20 instead of 5 fitted no closer (gap 0.15) and
# shortened the episodes. The shipped body prior continues from here with
# body_cpu_reach_bc_dense.
name: body_cpu_reach_bc
kind: body
env:
  id: "hoi_envs:BodyPrior-v0"
  kwargs:
    init_qpos: library
    pd_reference: standing
    external_drive: {share: 0.0, mode: wrist_target, track_gain: 0.3, track_spine_weight: 0.1,
                     report_actions: true}
  n_envs: 16
  n_workers: 2
ppo:
  n_steps: 64
  batch_size: 512
  n_epochs: 5
  learning_rate: 3.0e-5
  pi_net_arch: [256, 256]
  vf_net_arch: [256, 256]
# The teacher term: 5 x (sum over the 18 labelled hinges of the squared gap). At the shipped
# prior that sum is 0.42 per row; PPO's own gradient on a mean action is ~1/sigma = 18 per
# sample with random sign, ~0.8 per hinge over a 512-row minibatch, against the term's
# 2 x 5 x gap (~1.5 per hinge at the start).
policy: {latent_scale: 4.0, action_head_gain: 0.1, drive_bc_coef: 5.0}
latent: {dim: 16, steps_max: 30}
disc:
  hidden: [256, 256, 128]
  learning_rate: 3.0e-5
  enc_learning_rate: 5.0e-5
  batch_size: 256
  replay_capacity: 50000
  cond_dim: 6
rewards: {task: 0.5}
total_steps: 2000000
checkpoint_every: 25
best_metric: rollout/ep_len_mean

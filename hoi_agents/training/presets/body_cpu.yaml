# A 2-core CPU machine, ~30-45 min (2M steps at ~750-1,300 samples/s): overrides of the paper
# defaults, with the reason per group.
name: body_cpu
kind: body
# PD targets around the standing pose: zero action then stands (62 % of 10 s episodes vs a
# deep crouch that falls in 0.6 s around the limit centres), so the little exploration a CPU
# budget affords starts from balance. Library reference-state initialisation as the paper.
# 16 envs on two workers (this process and one worker process, MultiEnvSubprocVecEnv), one per
# core: end to end +16-24 % samples/s over one worker (busy machine, same runs).
# Two runs sharing the two cores: env.n_workers=1.
env: {id: "hoi_envs:BodyPrior-v0", kwargs: {init_qpos: library, pd_reference: standing}, n_envs: 16, n_workers: 2}
# Small nets and 1k-sample updates fit the CPU. The policy's sigma is small (0.055) on 57
# actions, so the per-update KL is steep in the lr: at 1e-4 it sat at 0.25-0.36 with ~64 % of
# the ratios clipped and episodes stayed at ~51 steps for 0.8M steps; at 3e-5 it is ~0.04
# (clip fraction ~0.35) and episodes grew to ~220 of 300 steps within 1.6M steps. A
# KL-adaptive lr (target 0.2) settled at ~5e-5 with KL ~0.4 and learned no balance in 0.5M.
ppo:
  n_steps: 64
  batch_size: 512
  n_epochs: 5
  learning_rate: 3.0e-5
  pi_net_arch: [256, 256]
  vf_net_arch: [256, 256]
# z scaled by 4 and a 10x action-head init gain so z moves the actions from the start.
policy: {latent_scale: 4.0, action_head_gain: 0.1}
# A small latent held 1-30 steps: what an encoder can learn from 1k-sample updates.
latent: {dim: 16, steps_max: 30}
# Small discriminator; lrs so it does not outrun the policy; encoder on its own, faster;
# encoder conditioned on the root and wrist targets (paper §4.1).
disc:
  hidden: [256, 256, 128]
  learning_rate: 3.0e-5
  enc_learning_rate: 5.0e-5
  batch_size: 256
  replay_capacity: 50000
  cond_dim: 6
# Target-following reward beside style and encoder rewards (paper A.2).
rewards: {task: 0.5}
total_steps: 2000000
checkpoint_every: 25
best_metric: rollout/ep_len_mean

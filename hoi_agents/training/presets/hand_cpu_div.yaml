# The synergy-only hand_cpu (before the grasp clips joined its demos) with a 10x stronger
# diversity objective (ours), to fine-tune a synergy-only hand_cpu checkpoint
# by seeding a run folder with it and resuming:
#   mkdir -p R/checkpoints
#   git show 5f08c17:hoi_agents/training/pretrained/hand_cpu/checkpoint.zip \
#     > R/checkpoints/ckpt_000002380800.zip
#   this preset's resolved config (total_steps = 2380800 + N) as R/config.yaml
#   python -m hoi_agents.train --resume R
# Why: at hand_cpu's weight 0.01 the diversity bonus sits at ~0.05 against ASE's target of 1,
# so the loss barely reaches the policy. Not yet measured: the 2026-12-21 run with this preset
# was resumed before --resume applied the run's config.yaml, so it trained at 0.01 (it is
# the shipped hand_cpu prior, whose figures are those of hand_cpu trained on to 5.38 M steps).
# One worker (the default, not listed): a fine-tune beside another run on the 2 cores.
name: hand_cpu_div
kind: hand
env: {id: "hoi_envs:HandPrior-v0", n_envs: 16}
ppo:
  n_steps: 64
  batch_size: 512
  n_epochs: 5
  learning_rate: 1.0e-4
  pi_net_arch: [256, 256]
  vf_net_arch: [256, 256]
policy: {latent_scale: 4.0, action_head_gain: 0.1, kl_adaptive_target: 0.1}
latent: {dim: 16, steps_max: 30}
disc:
  hidden: [256, 256, 128]
  learning_rate: 3.0e-5
  enc_learning_rate: 5.0e-5
  batch_size: 256
  replay_capacity: 50000
# ASE's weight is 0.01 (the paper's default here).
diversity: {weight: 0.1}
total_steps: 20000000
checkpoint_every: 25
best_metric: enc/alignment

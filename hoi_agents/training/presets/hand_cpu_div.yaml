# hand_cpu with a 10x stronger diversity objective (ours): fine-tuned from the 2026-12-15
# hand_cpu checkpoint (2.38 M steps) by seeding a run folder with it and resuming:
#   mkdir -p R/checkpoints
#   git show 5f08c17:hoi_agents/training/pretrained/hand_cpu/checkpoint.zip \
#     > R/checkpoints/ckpt_000002380800.zip
#   this preset's resolved config (total_steps = 2380800 + N) as R/config.yaml
#   python -m hoi_agents.train --resume R
# 3.0 M steps (2.38 -> 5.38 M; total_steps 5380960) in about 45 min on one core (one worker,
# torch 1 thread, ~1,100 samples/s). At the preset's weight 0.01 the diversity bonus sat at
# ~0.05 against ASE's target of 1, so the loss barely reached the policy; at 0.1 the final
# fingertip spread of 16 latents from one start, averaged over 8 starts (the report), rose
# 2.54 -> 4.07 cm, the encoder alignment 0.84 -> 0.89 and the z-sensitivity 2.3 -> 3.0 sigma,
# while the reached poses stayed as close to the demo poses (1.38 -> 1.34 cm).
# One worker (the default, not listed): the fine-tune shared the 2 cores with another run.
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
# ASE's weight is 0.01 (the paper's default here). In the fine-tune the bonus rose 0.050 ->
# 0.065 (first / last sixth of the updates) while the style reward rose too (0.68 -> 0.75).
diversity: {weight: 0.1}
total_steps: 20000000
checkpoint_every: 25
best_metric: enc/alignment

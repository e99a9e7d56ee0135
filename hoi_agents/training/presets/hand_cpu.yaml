# A 2-core CPU machine, ~1 h: overrides of the paper defaults, with the reason per group.
name: hand_cpu
kind: hand
# 16 envs in this process: enough samples per update for a stable discriminator.
env: {id: "hoi_envs:HandPrior-v0", n_envs: 16, vec_env: dummy}
# Small nets and 1k-sample updates fit the CPU; lr 1e-4 moves in ~1 h where the paper's 2e-5
# (tuned for 262k-sample batches) barely does; the KL-adaptive rate keeps updates near 0.01.
ppo:
  n_steps: 64
  batch_size: 512
  n_epochs: 5
  learning_rate: 1.0e-4
  pi_net_arch: [256, 256]
  vf_net_arch: [256, 256]
policy: {latent_scale: 4.0, kl_adaptive_target: 0.01}
# A few distinct z per rollout: a small latent held 1-30 steps is what an encoder can learn
# from 1k samples (held-out alignment 0.80 at dim 16 / hold 1-30 vs 0.29 at 64 / 1-150).
latent: {dim: 16, steps_max: 30}
# Small discriminator; lrs so it does not outrun the policy; encoder on its own, faster.
disc:
  hidden: [256, 256, 128]
  learning_rate: 3.0e-5
  enc_learning_rate: 5.0e-5
  batch_size: 256
  replay_capacity: 50000
total_steps: 20000000
checkpoint_every: 25
best_metric: enc/alignment

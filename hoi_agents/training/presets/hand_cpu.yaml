# A 2-core CPU machine, ~1 h: overrides of the paper defaults, with the reason per group.
name: hand_cpu
kind: hand
# 16 envs on two workers (this process and one worker process, MultiEnvSubprocVecEnv), one per
# core: end to end +13-22 % samples/s over one worker (busy machine, same runs).
# Two runs sharing the two cores: env.n_workers=1.
# Episodes start from the synergy poses and from frames of the grasp clips (rest, pre-shape,
# closing, holding, opening), so the policy sees the grasp states the discriminator calls real.
env:
  id: "hoi_envs:HandPrior-v0"
  kwargs: {reference_poses: "synergy+grasp"}
  n_envs: 16
  n_workers: 2
# The demo motions: the synergy finger clips and the hand closing on synthesised grasps of
# 200 training objects (the motion library's grasp group; the held-out split excluded).
demo_source_factory: "hoi_envs.motion.demo:hand_grasp_demo_source"
# Small nets and 1k-sample updates fit the CPU; lr 1e-4 moves within an hour where the
# paper's 2e-5 (tuned for 262k-sample batches) barely does.
ppo:
  n_steps: 64
  batch_size: 512
  n_epochs: 5
  learning_rate: 1.0e-4
  pi_net_arch: [256, 256]
  vf_net_arch: [256, 256]
# z must move the actions from the start: unit z (std 0.25 per component beside ~200
# unit-variance observation values) scaled by 4, and an action head 10x SB3's init gain
# (initial z-sensitivity 0.05 -> 0.47 sigma). With fixed sigma = 0.055 the per-epoch KL of a
# 1e-4 step is ~0.1 on the hand: the adaptive rate holds it there.
policy: {latent_scale: 4.0, action_head_gain: 0.1, kl_adaptive_target: 0.1}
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

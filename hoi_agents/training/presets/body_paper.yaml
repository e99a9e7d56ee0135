# The paper's scale (appendix B.3, §3) with ASE's settings where the paper is silent.
# For GPU clusters: 8192 envs x 32 steps = 262,144 samples per update, 40k updates.
name: body_paper
kind: body
env: {id: "hoi_envs:BodyPrior-v0", kwargs: {init_qpos: library}, n_envs: 8192, vec_env: subproc}
ppo:
  n_steps: 32                 # paper B.3
  batch_size: 16384           # ASE minibatch_size
  n_epochs: 6                 # ASE mini_epochs
  learning_rate: 2.0e-5       # paper §3
  gamma: 0.99                 # paper §3
  gae_lambda: 0.95            # ASE tau
  clip_range: 0.2             # ASE e_clip
  log_std_init: -2.9          # ASE sigma_init (fixed sigma)
  fixed_log_std: true         # paper: constant variance
  pi_net_arch: [1024, 1024, 512]   # paper: 4-layer MLP; widths from ASE
  vf_net_arch: [1024, 1024, 512]
latent: {dim: 64, steps_min: 1, steps_max: 150}   # ASE
disc:
  hidden: [1024, 1024, 512]   # paper: 3 shared layers; ASE widths
  learning_rate: 2.0e-5
  batch_size: 4096            # ASE amp_minibatch_size
  minibatches: 8
  replay_capacity: 200000     # ASE amp_replay_buffer_size
  replay_keep_prob: 0.01      # ASE amp_replay_keep_prob
  cond_dim: 6                 # t_b, t_h (paper §4.1)
diversity: {weight: 0.01, target: 1.0, batch_size: 16384, minibatches: 6}
rewards: {task: 0.5, style: 0.5, enc: 0.5, style_scale: 2.0, enc_scale: 1.0}
total_steps: 10485760000      # 40k updates x 262,144 samples (paper B.3)
checkpoint_every: 50          # ASE save_frequency

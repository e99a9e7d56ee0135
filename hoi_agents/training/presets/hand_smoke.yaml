# Seconds-long smoke run (CI, tests): tiny nets, a few hundred steps.
name: hand_smoke
kind: hand
env: {id: "hoi_envs:HandPrior-v0", n_envs: 2, vec_env: dummy}
# Tiny nets and batches so a run takes seconds; lrs high enough to move in 4 updates.
ppo: {n_steps: 64, batch_size: 64, n_epochs: 2, learning_rate: 3.0e-4, pi_net_arch: [16], vf_net_arch: [16]}
latent: {dim: 8}
disc: {hidden: [16, 16, 16], learning_rate: 1.0e-3, enc_learning_rate: 1.0e-3, batch_size: 32, minibatches: 2, replay_capacity: 2048, replay_keep_prob: 1.0}
total_steps: 256
checkpoint_every: 2

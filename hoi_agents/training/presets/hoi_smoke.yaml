# Seconds: a few PPO updates on tiny nets (tests and a first look at the pipeline).
name: hoi_smoke
kind: hoi
env: {n_envs: 2}
objects: [sphere]  # the quickest grasp synthesis (~4 s) for a fresh cache
ppo: {n_steps: 16, batch_size: 32, n_epochs: 1, pi_net_arch: [16], vf_net_arch: [16]}
stages: {switch_steps: 32}
total_steps: 64
checkpoint_every: 1

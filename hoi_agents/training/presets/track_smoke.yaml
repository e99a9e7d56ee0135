# Seconds-long smoke run of the motion tracker (CI, tests): tiny nets, a few hundred steps.
name: track_smoke
kind: body
env: {id: "hoi_envs:BodyTracking-v0", n_envs: 2, vec_env: dummy}
ppo: {n_steps: 64, batch_size: 64, n_epochs: 2, learning_rate: 3.0e-4, gamma: 0.95, log_std_init: -2.0, pi_net_arch: [16], vf_net_arch: [16]}
latent: {dim: 1}
rewards: {task: 1.0, task_reward_only: true}
total_steps: 256
checkpoint_every: 2

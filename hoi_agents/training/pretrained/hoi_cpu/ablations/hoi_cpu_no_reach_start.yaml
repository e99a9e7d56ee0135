# Ablation: the hoi_cpu preset without the reach-start curriculum (every training episode
# from the plain standing start), the measure of what the curriculum buys.
# Run: python -m hoi_agents.train hoi --config hoi_agents/training/pretrained/hoi_cpu/ablations/hoi_cpu_no_reach_start.yaml --out runs
name: hoi_cpu_no_reach_start
kind: hoi
env: {n_envs: 8, vec_env: subproc, kwargs: {init_distance: [0.3, 0.45], reach_start: 0.0}}
objects: [box, cylinder, sphere, mug_procedural, mug]
task_reward: {w_jerk: 1.0e-7}
policy:
  llc_steps: 2
  residual_joints: [spine1, spine2, spine3, right_collar, right_shoulder, right_elbow]
  residual_scale: 1.0
stages: {switch_steps: 1200000}
ppo:
  n_steps: 128
  batch_size: 256
  n_epochs: 5
  pi_net_arch: [256, 256]
  vf_net_arch: [256, 256]
total_steps: 2000000
checkpoint_every: 20

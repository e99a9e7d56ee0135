# Ablation: the hoi_cpu preset acting on the 105 PD residuals directly (no priors), the
# baseline that shows what the priors buy; same starts as hoi_cpu (0.3-0.45 m, half of the
# training episodes at an IK pre-grasp). Its best chance: PD targets around the standing pose
# (the limits' centre is a crouch that falls in 0.4 s) and ASE's sigma e^-2.9 on the residuals
# (e^-1.6 = 0.2 of the half range makes the body fall at once), with lr 5e-6 (2e-5 clipped
# 70 % of the PPO ratios at that sigma, measured on the previous preset).
# Run: python -m hoi_agents.train hoi --config hoi_agents/training/pretrained/hoi_cpu/ablations/hoi_cpu_joint.yaml --out runs
name: hoi_cpu_joint
kind: hoi
env: {n_envs: 8, vec_env: subproc, kwargs: {pd_reference: standing, init_distance: [0.3, 0.45], reach_start: 0.5}}
objects: [box, cylinder, sphere, mug_procedural, mug]
task_reward: {w_jerk: 1.0e-7}
policy: {action_mode: joint, llc_steps: 2}
stages: {switch_steps: 1200000}
ppo:
  n_steps: 128
  batch_size: 256
  n_epochs: 5
  log_std_init: -2.9
  learning_rate: 5.0e-6
  pi_net_arch: [256, 256]
  vf_net_arch: [256, 256]
total_steps: 2000000
checkpoint_every: 20

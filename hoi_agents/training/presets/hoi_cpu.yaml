# Fits a 2-core CPU machine (~210 high-level steps/s per process with both priors in the
# loop, alone; ~60 beside other jobs): small nets, two simulation steps per latent (the
# priors run closed-loop in between), the paper's learning rate (1e-4 clipped 62 % of the
# PPO ratios, measured), stage 2 after 600k steps at the latest. Objects: those whose grasp
# references start above the table (box and cylinder references start with the wrist below
# the table top, which FullBodyGrasp-v0 cannot reset to yet).
name: hoi_cpu
kind: hoi
# Starts 0.35-0.55 m from the object (the paper's 0.6-1.5 m needs walking, which the cpu body
# prior has not learned: it balances in place); one worker process per env keeps both cores
# busy (the frozen priors run in each env's process).
env: {n_envs: 8, vec_env: subproc, kwargs: {init_distance: [0.35, 0.55]}}
objects: [sphere, mug_procedural, mug]
# The wrist-jerk cost (ours, 1e-5) reaches -15 per step while the humanoid stumbles (-1.5
# at 1e-6, measured), so the mixed reward is negative and ending the episode early pays;
# at 1e-7 it stays a regulariser below the style reward.
task_reward: {w_jerk: 1.0e-7}
# The cpu body prior balances (most 10 s episodes upright) but does not move its wrist
# towards the wrist target (reduction ~0): the right arm's hinges also take a residual from
# the high-level policy (the default 0.3 x half range per unit) so that it can reach.
policy:
  llc_steps: 2
  residual_joints: [right_collar, right_shoulder, right_elbow]
stages: {switch_steps: 600000}
ppo:
  n_steps: 128
  batch_size: 256
  n_epochs: 5
  pi_net_arch: [256, 256]
  vf_net_arch: [256, 256]
total_steps: 2000000
checkpoint_every: 20

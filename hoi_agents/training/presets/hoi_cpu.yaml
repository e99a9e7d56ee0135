# Fits a 2-core CPU machine (~210 high-level steps/s per process with both priors in the
# loop, alone; ~60 beside other jobs): small nets, two simulation steps per latent (the
# priors run closed-loop in between), the paper's learning rate (1e-4 clipped 62 % of the
# PPO ratios, measured), stage 2 after 600k steps at the latest. Objects: those whose grasp
# references start above the table (box and cylinder references start with the wrist below
# the table top, which FullBodyGrasp-v0 cannot reset to yet).
name: hoi_cpu
kind: hoi
# Starts 0.35-0.55 m from the object (the paper's 0.6-1.5 m needs walking, which the cpu body
# prior has not learned: it balances in place). From there the grasp references lie 0.6-0.8 m
# from the right shoulder, beyond the arm's 0.53 m: the trunk must bend forward. Half of the
# training episodes start with spine and arm posed by IK at a pre-grasp 6 cm back from the
# reference (reach_start; a loaded policy is always evaluated from the plain standing start),
# so that the grasp is seen from the first updates on. One worker process per env keeps both
# cores busy (the frozen priors run in each env's process).
env: {n_envs: 8, vec_env: subproc, kwargs: {init_distance: [0.35, 0.55], reach_start: 0.5}}
objects: [sphere, mug_procedural, mug]
# The wrist-jerk cost (ours, 1e-5) reaches -15 per step while the humanoid stumbles (-1.5
# at 1e-6, measured), so the mixed reward is negative and ending the episode early pays;
# at 1e-7 it stays a regulariser below the style reward.
task_reward: {w_jerk: 1.0e-7}
# The cpu body prior balances (most 10 s episodes upright) but does not move its wrist
# towards the wrist target (reduction ~0): the spine's and the right arm's hinges also take a
# residual from the high-level policy so that it can bend and reach. The IK pre-grasp poses
# lie up to ~1 half range from the standing pose in spine1_x and 0.8 in right_shoulder_y
# (measured): 0.6 x half range per unit lets the residual hold them with the prior's help.
policy:
  llc_steps: 2
  residual_joints: [spine1, spine2, spine3, right_collar, right_shoulder, right_elbow]
  residual_scale: 0.6
stages: {switch_steps: 600000}
ppo:
  n_steps: 128
  batch_size: 256
  n_epochs: 5
  pi_net_arch: [256, 256]
  vf_net_arch: [256, 256]
total_steps: 2000000
checkpoint_every: 20

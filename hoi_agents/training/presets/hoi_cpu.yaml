# Fits a 2-core CPU machine (160-340 high-level samples/s end to end on the 2 cores with
# nothing else running, depending on how often episodes reset; the priors run through NumPy
# copies of their nets): small nets, two simulation steps per latent (the priors run closed-loop in between),
# learning rate 2e-5 (the paper's 1e-4 clipped 62 % of the PPO ratios, measured). Stage 2 once
# half of the last 100 training episodes reach the stage-1 grasp, at 2 M steps at the latest:
# on this budget the stage-1 grasp is what is still being learned (the reach and contact terms
# were rising at 1.1 M steps). Objects: the report's four (of the flat box's synthesised
# references only those whose wrist starts above the table top are kept).
name: hoi_cpu
kind: hoi
# Starts 0.3-0.45 m from the object (the paper's 0.6-1.5 m needs walking, which the cpu body
# prior has not learned: it balances in place). Even so the grasp references lie 0.6-0.8 m
# from the right shoulder, beyond the arm's 0.53 m: the trunk must bend forward (IK with spine
# and arm within the commandable range reaches the pre-grasp of 47-80 % of the episodes from
# here; from 0.35-0.55 m with the hinges held within 0.6 half ranges, 17-37 %; measured on the
# mug, procedural mug and sphere). Half of the training episodes start with spine
# and arm posed by IK at a pre-grasp 6 cm back from the reference (reach_start; a loaded
# policy is always evaluated from the plain standing start), so that the grasp is seen from
# the first updates on. The 8 envs run on two workers (this process and one worker process,
# 4 envs each, MultiEnvSubprocVecEnv; the frozen priors are loaded once per process, 2 copies
# instead of 8): random latents stepped 488-531 env steps/s against 329-373 with one process
# per env (SubprocVecEnv), same run; end to end (PPO from scratch, 3 x 1024 samples, nothing
# else running) 284 and 191 samples/s against 288 and 163 in two runs: the rollout takes
# 84-87 % of the time there, the PPO update 8-10 %. All envs in worker processes
# (local_worker off) measured 180 (2 workers) and 153 (4).
# The object is turned so that the reference faces the right arm (object_yaw: reach, the
# env's default; with any turn about half of the synthesised references turned the hand in
# ways the arm's joint limits do not allow, 7-13 cm off after IK, measured). Only the
# references the arm reaches at that yaw are kept (reference_reach: the wrist and knuckles
# within a mean 5 cm after IK; every reference of the four objects passes, at 0.4-3.3 cm).
# A drop of the free object does not end a training episode (terminate_on_drop: false): with
# it ending the episode a stage-2 try learned to keep its hand off the object.
env:
  n_envs: 8
  vec_env: multi
  n_workers: 2
  kwargs: {init_distance: [0.3, 0.45], reach_start: 0.5, reach_retreat: [0.06, 0.25],
           reference_reach: 0.05, terminate_on_drop: false}
objects: [box, cylinder, sphere, mug_procedural]
# The wrist-jerk cost (ours, 1e-5) reaches -15 per step while the humanoid stumbles (-1.5
# at 1e-6, measured), so the mixed reward is negative and ending the episode early pays;
# at 1e-7 it stays a regulariser below the style reward.
task_reward: {w_jerk: 1.0e-7}
# The cpu body prior balances (most 10 s episodes upright) but does not move its wrist
# towards the wrist target (reduction ~0): the spine's and the right arm's hinges also take a
# residual from the high-level policy so that it can bend and reach. The IK pre-grasp poses
# lie up to ~1 half range from the standing pose (spine1_x, right_shoulder_y; measured): a
# full half range per unit lets the residual hold any pose the env's actions can command.
# The cpu hand prior, trained without objects, does not close the hand around one from its
# latent (pushing the fingers to the reference pose, scripted, takes the fingers there in 5
# decisions): the finger blend lets the policy choose how far the fingers go towards the
# episode's reference grasp pose, and the wrist's residual lets it turn the hand, which the
# hand prior drives without knowing where the object is.
policy:
  llc_steps: 2
  residual_joints: [spine1, spine2, spine3, right_collar, right_shoulder, right_elbow,
                    right_wrist]
  residual_scale: 1.0
  finger_blend: true
stages: {switch_steps: 2000000}
ppo:
  n_steps: 128
  batch_size: 256
  n_epochs: 5
  pi_net_arch: [256, 256]
  vf_net_arch: [256, 256]
total_steps: 3000000
checkpoint_every: 20

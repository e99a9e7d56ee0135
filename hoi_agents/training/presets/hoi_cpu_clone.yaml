# The hoi_cpu settings with the approach cloned from a scripted grasp before PPO (2-core CPU).
# The policy holds the spine, the right arm and the legs at the pose an episode starts them in
# (residual_mode hold, no per-hinge actions) and moves the spine and arm only through a wrist
# target the env keeps (wrist_control + wrist_target: six actions move the target, the env
# steers the wrist to it by damped least squares with the spine 10x dearer and the legs out of
# it, and the observation shows the target's error and the finger blend's weight). The legs
# are held because the cpu body prior, trained to balance with its own arms, falls when
# another controller bends the trunk and reaches: a scripted reach from the standing start
# reached the stage-1 grasp in 3 of 24 episodes with the prior on the legs, 15 of 24 with them
# held (box, sphere, procedural mug, cylinder; measured). Without per-hinge actions, because
# in hold mode PPO biased those rows into a drift of the held targets that made the humanoid
# fall within 4 s. The body prior still drives the left arm, neck and head; the fingers follow
# the finger blend between the pre-shape of the reference's grip (finger_blend_open) and the
# reference grasp, its weight ramped over 1.2 s (finger_blend_ramp_s): with the hand prior's
# fingers and an unramped blend the scripted grasp lifted the free object in none of 24
# standing starts, with these in 7 of 24. The held targets stay within the joints' control
# range (hold_limits, the default; a target past it had wound up and made the wrist overshoot).
# Before PPO, 1200 episodes of the scripted grasp are cloned into the policy, its value net
# and its observation normaliser. The teacher is
# hoi_agents.hierarchical.scripted_target.TargetGrasp, which decides from the state alone
# (what it holds is the env's target, in the observation) and reads the blend weight with
# margins (open up to 0.1, closed from 0.9). controller_reference adds what its wrist actions
# are computed from to the observation (the reference's wrist pose minus the target's, the
# reference's approach axis): the fit's action MSE fell from 0.0022 to 0.0013 and, over the
# validation seeds 20000-20039, clone seed 0 scored stage-1 grasp / grasp success 0.49 / 0.32
# with it against 0.51 / 0.275 without, and seed 1 0.55 / 0.44 with it (against 0.36 / 0.09
# without, seeds 20000-20019). The shipped policy is seed 1, the preset's seed (report seeds
# 10000-10009: 0.60 / 0.50; the teacher 0.70 / 0.53). Neither teacher noise (imitate_noise 0.05) nor a DAgger round
# improved the clone on validation seeds (measured before controller_reference). Clones still
# vary with the seed, so train a few seeds and choose on seeds apart from the ones reported.
# One stage (the object free from the start, a quarter of the envs with it fixed): the
# scripted grasp lifts the free object, so the clone learns the lift too. PPO at lr 1e-5 for
# 10 updates (10,240 steps), then the run ends: longer PPO lowered what the clone does
# (twist-mode clone: stage-1 grasp 0.50 -> 0.375, grasp success 0.25 -> 0.175 at 20k steps;
# at lr 5e-5 the box success was gone after 61k steps, the approach quicker and sloppier,
# pushing the object away). Exploration noise: sigma e^-2.3 on the latents and the blend,
# e^-3 on the wrist actions.
name: hoi_cpu_clone
kind: hoi
seed: 1
env:
  n_envs: 8
  vec_env: multi
  n_workers: 2
  kwargs: {init_distance: [0.3, 0.45], reach_start: 0.3, grasp_start: 0.2,
           reach_retreat: [0.06, 0.25], reference_reach: 0.05, terminate_on_drop: false}
objects: [box, cylinder, sphere, mug_procedural]
# The priors the shipped policy was trained with (copies beside it), so this preset trains
# that policy again whatever priors are shipped later; "body" / "hand" take the shipped ones.
body_prior: hoi_cpu/priors/body.zip
hand_prior: hoi_cpu/priors/hand.zip
task_reward: {w_jerk: 1.0e-7, trajectory_gate: carried}
policy:
  llc_steps: 2
  residual_joints: [spine1, spine2, spine3, right_collar, right_shoulder, right_elbow,
                    right_wrist, left_hip, right_hip, left_knee, right_knee, left_ankle,
                    right_ankle]
  residual_scale: 0.1
  residual_mode: hold
  residual_actions: false
  finger_blend: true
  finger_blend_open: preshape
  finger_blend_ramp_s: 1.2
  wrist_control: true
  wrist_target: true
  controller_reference: true
  twist_joint_weights: {spine1: 0.1, spine2: 0.1, spine3: 0.1, left_hip: 1.0e-6,
                        right_hip: 1.0e-6, left_knee: 1.0e-6, right_knee: 1.0e-6,
                        left_ankle: 1.0e-6, right_ankle: 1.0e-6}
stages: {two_stage: false, fixed_share: 0.25}
ppo:
  n_steps: 128
  batch_size: 256
  n_epochs: 5
  learning_rate: 1.0e-5
  target_kl: 0.03
  log_std_init: -2.3
  log_std_held: -3.0
  pi_net_arch: [256, 256]
  vf_net_arch: [256, 256]
imitate_episodes: 1200
total_steps: 10240
checkpoint_every: 10

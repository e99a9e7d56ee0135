# body_cpu_external with a wider drive, towards what the scripted hand-object reach does to
# the trunk and right arm (BodyPrior-v0's external_drive, ours). Fine-tuned from the shipped
# body_cpu checkpoint (4.30 M steps, itself body_cpu_external's) by seeding a run folder with
# it and resuming, as body_cpu_external's comments describe (ckpt_000004300800.zip;
# total_steps 7300800), one worker, torch 1 thread: stopped at 7.09 M steps after 60 min
# (470-800 samples/s beside another run), kept-best by mean episode length at 6.60 M (204 steps against 194 at
# the start). Not shipped: 20 ten-second episodes, seeds 1000-1019, upright for the shipped
# prior -> kept-best (-> last, 7.09 M): plain 19 -> 20 (17), old drive 17 -> 18 (20), old
# drive + 1 kg 16 -> 18 (20), this drive 7 -> 7 (12), this drive + 1 kg 11 -> 10 (13); zero
# action 6, 1, 0, 0, 0. The scripted reach with the legs on the prior (4 objects, seeds
# 30000-30005 and 10000-10005, 48 stage-1 and 48 stage-2 episodes): stage-1 grasp 22 -> 18
# (25), grasp success 12 -> 2 (2); legs held (hoi_cpu's priors) 33 and 19. Mean episode length flat at 160-185
# steps for the first 1.3 M steps, approx KL per update 0.10-0.15 throughout.
name: body_cpu_reach
kind: body
# Half the episodes driven, 0-1 kg in the hand (as body_cpu_external). Measured on the scripted
# reach (hoi_cpu_clone's ScriptedGrasp, box/cylinder/sphere/procedural mug, seeds 10000-10005,
# stage 1 and 2): it takes the right collar to its limits (collar_x -0.29 of -0.30, collar_z
# 0.40 of 0.40) and twists spine1 by up to 0.3 rad; with the legs on the body prior it also
# bends the spine 2-3x more than with them held (spine1_x 0.23, spine1-3_y 0.11-0.13 each at
# 2 s, against 0.11 and 0.08). Hence: arm draws over the full commandable range (amplitude
# 1); spine per axis, bends as before (0.2: up to 0.18 rad forwards per joint; 0.5 on every
# axis made every episode fall), twist 0.75 (up to 0.3 rad per joint); half of the poses
# drawn around the reach's pose (arm: its mean at the stage-1 grasp with the legs held;
# spine: the forward and side bends with the legs on the prior), spread 0.35. The shipped
# prior, every episode driven without load, 20 starts (seeds 2000-2019): upright 6 of 20
# (zero action 0; spread 0.5, arm-only reach pose: 4 of 20).
env:
  id: "hoi_envs:BodyPrior-v0"
  kwargs:
    init_qpos: library
    pd_reference: standing
    external_drive:
      share: 0.5
      amplitude: 1.0
      spine_axis_amplitude: [0.2, 0.2, 0.75]
      load_kg: [0.0, 1.0]
      reach_share: 0.5
      reach_spread: 0.35
      reach_pose: {right_collar_x: -0.22, right_collar_y: 0.38, right_collar_z: 0.29,
                   right_shoulder_x: 0.13, right_shoulder_y: 0.31, right_shoulder_z: 1.31,
                   right_elbow_x: 0.24, right_elbow_y: 0.13, right_elbow_z: -0.18,
                   spine1_x: 0.2, spine2_x: 0.12, spine3_x: 0.05,
                   spine1_y: 0.12, spine2_y: 0.12, spine3_y: 0.12}
  n_envs: 16
ppo:
  n_steps: 64
  batch_size: 512
  n_epochs: 5
  learning_rate: 3.0e-5
  pi_net_arch: [256, 256]
  vf_net_arch: [256, 256]
policy: {latent_scale: 4.0, action_head_gain: 0.1}
latent: {dim: 16, steps_max: 30}
disc:
  hidden: [256, 256, 128]
  learning_rate: 3.0e-5
  enc_learning_rate: 5.0e-5
  batch_size: 256
  replay_capacity: 50000
  cond_dim: 6
rewards: {task: 0.5}
total_steps: 2000000
checkpoint_every: 25
best_metric: rollout/ep_len_mean

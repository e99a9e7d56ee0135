# body_cpu_external with a wider drive, towards what the scripted hand-object reach does to
# the trunk and right arm (BodyPrior-v0's external_drive, ours; figures measured on this
# machine, seeds in the pretrained README). Draft: figures follow the fine-tune.
name: body_cpu_reach
kind: body
# Half the episodes driven, 0-1 kg in the hand (as body_cpu_external). Arm draws over the
# full commandable range (amplitude 1): the scripted reach takes the right collar to its
# limits (collar_x -0.29 of -0.30, collar_z 0.40 of 0.40). Spine per axis: bends as before
# (0.2: up to 0.18 rad forwards per joint; 0.5 on every axis made every episode fall), twist
# 0.75 (up to 0.3 rad per joint, as the reach's spine1_z). Half the poses drawn around the
# reach's mean pose at the stage-1 grasp (legs held, 18 grasps of 24 stage-1 and 16 of 24
# stage-2 starts, box/cylinder/sphere/procedural mug, seeds 10000-10005), spread 0.5.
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
      reach_spread: 0.5
      reach_pose: {right_collar_x: -0.22, right_collar_y: 0.38, right_collar_z: 0.29,
                   right_shoulder_x: 0.13, right_shoulder_y: 0.31, right_shoulder_z: 1.31,
                   right_elbow_x: 0.24, right_elbow_y: 0.13, right_elbow_z: -0.18}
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

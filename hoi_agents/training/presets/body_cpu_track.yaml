# body_cpu_external with the closed-loop reach as the drive (BodyPrior-v0's external_drive
# mode wrist_target, ours): in half of the episodes the spine and right arm reach for the
# episode's wrist target by damped least squares (gain 0.3, spine weight 0.1, as the
# hand-object policy's wrist twist weighs it), 0-1 kg in the hand; the legs are the policy's
# to keep the body up while the trunk leans. Fine-tuned from the shipped body_cpu checkpoint
# (4.30 M steps) by seeding a run folder with it and resuming, as body_cpu_external's comments
# describe (ckpt_000004300800.zip; total_steps 7300800), one worker, torch 1 thread: stopped
# at 5.58 M steps after 32 min (~800 samples/s beside other jobs). Not shipped: 20 ten-second
# episodes from library starts, shipped prior -> 5.58 M: undriven upright 90 % -> 80 %
# (alignment 0.69 -> 0.75), every episode driven 75 % -> 75 % (wrist-target distance reduced
# 58 % -> 71 %, by the drive); the hand-object reach with the legs on the prior (TargetGrasp,
# 4 objects x 6 standing starts, stage 1) reached 6 -> 9 of 24 (11 at 5.09 M; legs held: 17).
# Mean episode length flat at 160-205 steps, approx KL per update ~0.05.
name: body_cpu_track
kind: body
env:
  id: "hoi_envs:BodyPrior-v0"
  kwargs:
    init_qpos: library
    pd_reference: standing
    external_drive: {share: 0.5, mode: wrist_target, track_gain: 0.3, track_spine_weight: 0.1,
                     load_kg: [0.0, 1.0]}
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

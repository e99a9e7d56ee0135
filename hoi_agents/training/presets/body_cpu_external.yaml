# body_cpu with the trunk and right arm driven from outside in half of the episodes
# (BodyPrior-v0's external_drive, ours): the hand-object policy moves the spine and the right
# arm of the body prior's humanoid, and the body prior has to keep it upright meanwhile, with
# a load in the hand. Everything else as body_cpu (see that preset for the reasons).
# Fine-tuned from the shipped body_cpu checkpoint (1.59 M steps) by seeding a run folder with
# it and resuming: mkdir -p R/checkpoints; cp hoi_agents/training/pretrained/body_cpu/
# checkpoint.zip R/checkpoints/ckpt_000001587200.zip; this preset's resolved config (with
# total_steps = 1587200 + N) as R/config.yaml; python -m hoi_agents.train --resume R. 3.5 M
# steps (~75 min at ~700 samples/s, one core): upright in 10 s episodes from library starts,
# 20 seeds, the shipped prior -> this one at 5.12 M steps: undriven 16 -> 18 of 20, driven
# 0 -> 17, driven with 1 kg 0 -> 18 (zero action 6, 3, 0); a scripted reach with the prior on
# the legs (hoi_cpu_clone's scripted grasp, legs off the held joints, 24 standing starts)
# reached the stage-1 grasp 4 -> 13 of 24 (legs held: 17).
name: body_cpu_external
kind: body
# Half the episodes driven: the other half keeps the undriven balance body_cpu learned.
# Right-arm reach poses at half range, spine at a fifth, 0-1 kg in the hand. The scripted
# reach moves the right collar to its limits and twists the spine up to 0.3 rad (spine1_z),
# beyond these draws (collar half range, spine twist 0.08 rad). Shipped body_cpu prior, 20
# library starts, driven every episode without load: upright 0 of 20 (zero action 3 of 20). One env worker (the default,
# not listed): the run shares a 2-core machine.
env:
  id: "hoi_envs:BodyPrior-v0"
  kwargs:
    init_qpos: library
    pd_reference: standing
    external_drive: {share: 0.5, amplitude: 0.5, spine_amplitude: 0.2, load_kg: [0.0, 1.0]}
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

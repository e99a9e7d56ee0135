# The body prior taught to walk by the motion tracker (tracking-first, second stage): the
# episodes are BodyTracking-v0's reference episodes (goal-directed walks and the default
# body clips) seen and driven as BodyPrior-v0 sees and drives them (action_mode: prior), the
# root and wrist targets where the reference next comes to rest. The shipped tracker labels
# every state the prior visits (env.teacher) and the kickstarting term fits the prior to it
# (policy.drive_bc_coef, DAgger's state distribution); style and skill-encoder rewards over
# the body clips and the walks, and the body prior's task reward towards the targets.
name: body_walk_cpu
kind: body
env:
  id: "hoi_envs:BodyTracking-v0"
  kwargs: {action_mode: prior}
  n_envs: 16
  n_workers: 2
  teacher: track_cpu
demo_source_factory: hoi_envs.motion.demo:body_walk_demo_source
# The body_cpu preset's learning settings (its comments give the reasons).
ppo:
  n_steps: 64
  batch_size: 512
  n_epochs: 5
  learning_rate: 3.0e-5
  pi_net_arch: [256, 256]
  vf_net_arch: [256, 256]
policy: {latent_scale: 4.0, action_head_gain: 0.1, drive_bc_coef: 5.0}
latent: {dim: 16, steps_max: 30}
disc:
  hidden: [256, 256, 128]
  learning_rate: 3.0e-5
  enc_learning_rate: 5.0e-5
  batch_size: 256
  replay_capacity: 50000
  cond_dim: 6
rewards: {task: 0.5}
total_steps: 10000000
checkpoint_every: 25
best_metric: rollout/ep_len_mean

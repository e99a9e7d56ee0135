# Ablation variants of the hand-object policy for `python -m hoi_agents.ablate hoi`: each one
# is the chosen preset (default hoi_cpu) with these overrides, trained for the same budget.
# The paper's Tab. 3 (two-stage training, target guidance, the priors) and ours (reach starts,
# finger blend, residuals). `overrides` take HOIRunConfig's nested form; mappings merge into
# the preset's (env.kwargs keeps init_distance), other values (lists too) replace it. The runner
# sets name and total_steps; every variant keeps the preset's objects, task reward, decision
# rate and checkpoint_every. residual_joints and finger_blend exist in latent mode only.
variants:
  - name: full
    description: the preset unchanged (two stages, target guidance, priors, every addition of ours)
    overrides: {}
  - name: single_stage
    description: one stage, the object free from the start (paper Tab. 3, w/o two-stage training)
    overrides:
      stages: {two_stage: false}
  - name: no_target_guidance
    description: >-
      the body prior's goal is zeros instead of the trajectory's next root and wrist targets
      (paper Tab. 3, w/o target guidance)
    overrides:
      policy: {target_guidance: false}
  # Its best chance: PD targets around the standing pose (the limits' centre is a crouch that
  # falls in 0.4 s), ASE's sigma e^-2.9 on the residuals (e^-1.6 makes the body fall at once)
  # and lr 5e-6 (2e-5 clipped 70 % of the PPO ratios at that sigma).
  - name: joint_space
    description: >-
      actions on the 105 PD residuals, no priors (paper Tab. 3, w/o priors): PD targets around
      standing, sigma e^-2.9, lr 5e-6, no residual joints or finger blend
    overrides:
      env: {kwargs: {pd_reference: standing}}
      policy: {action_mode: joint, residual_joints: [], finger_blend: false}
      ppo: {log_std_init: -2.9, learning_rate: 5.0e-6}
  - name: no_reach_start
    description: every training episode from the plain standing start (no IK pre-grasp starts)
    overrides:
      env: {kwargs: {reach_start: 0.0}}
  - name: no_finger_blend
    description: the hand prior alone drives the fingers (no blend towards the reference grasp)
    overrides:
      policy: {finger_blend: false}
  - name: no_residuals
    description: >-
      no residuals on spine, right arm and wrist: latent actions and the finger blend (the
      paper's policy but for the blend)
    overrides:
      policy: {residual_joints: []}
  - name: all_references
    description: >-
      every usable synthesised grasp reference, also those the right arm cannot reach from the
      standing start (no reference_reach filter)
    overrides:
      env: {kwargs: {reference_reach: null}}
  - name: early_trajectory
    description: >-
      the trajectory's targets advance as soon as the wrist reaches them, also before the
      object is held (trajectory_start reached)
    overrides:
      env: {kwargs: {trajectory_start: reached}}

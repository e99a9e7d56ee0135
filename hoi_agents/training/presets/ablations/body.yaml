# Ablation variants of the body prior for `python -m hoi_agents.ablate body`: each one is
# the chosen preset (default body_cpu) with these overrides, trained for the same budget.
# `overrides` take RunConfig's nested form; mappings merge into the preset's (env.kwargs
# keeps init_qpos), other values replace it. The runner sets name and total_steps; every
# variant keeps the preset's checkpoint_every and best_metric, so each is scored alike.
variants:
  - name: all_fixes
    description: the preset unchanged (every fix on)
    overrides: {}
  - name: shipped
    description: >-
      the first shipped cpu prior (commit 07eed12) on today's fields; not reproducible:
      diversity as 2 extra steps on a shared Adam (now inside the PPO loss), one optimiser for
      discriminator and encoder (now two at its lr), targets resampled before the reward
    overrides:
      env: {n_envs: 4, kwargs: {init_qpos: library, pd_reference: limits_centre}}
      ppo: {n_steps: 256, learning_rate: 3.0e-5, log_std_init: -2.0}
      latent: {dim: 64, steps_max: 150}
      disc: {learning_rate: 1.0e-4, enc_learning_rate: 1.0e-4, mask_demo_constant: false}
      policy:
        normalize_obs: false
        latent_scale: 1.0
        action_head_gain: 0.01
        bounds_coef: 0.0
        kl_adaptive_target: null
  - name: no_sigma_fix
    description: exploration log sigma -2.0 (sigma 0.135, the shipped one) instead of -2.9
    overrides:
      ppo: {log_std_init: -2.0}
  - name: no_pd_standing
    description: PD targets around the joint limits' centre (the paper's) instead of standing
    overrides:
      env: {kwargs: {pd_reference: limits_centre}}
  - name: no_diversity
    description: >-
      diversity weight 0 (the shipped separate-step diversity no longer exists: this
      measures what the in-loss term adds)
    overrides:
      diversity: {weight: 0.0}
  - name: no_obs_norm
    description: no running observation normalisation at the policy input
    overrides:
      policy: {normalize_obs: false}
  - name: no_latent_scale
    description: z enters the policy unscaled, with SB3's action-head init gain 0.01
    overrides:
      policy: {latent_scale: 1.0, action_head_gain: 0.01}

# The paper's scale: every other value is the dataclass default (paper §3 and B.3; ASE where
# the paper is silent).
name: body_paper
kind: body
# Reference state initialisation from the motion library; PD targets around the joint-limit
# centres (the paper's actuation).
# The paper's 8192 envs as worlds of the batched core, stepped by MuJoCo Warp on the GPU
# (pip install 'hoi[warp]'; no GPU or no Warp is an error, never a silent CPU run).
env: {id: "hoi_envs:BodyPrior-v0", kwargs: {init_qpos: library, pd_reference: limits_centre},
      vec_env: batched, backend: "mujoco_warp:cuda"}
# The body encoder is conditioned on the root and wrist targets t_b, t_h (paper §4.1).
disc: {cond_dim: 6}
# The body prior adds its target-following reward (paper A.2) to style and encoder rewards.
rewards: {task: 0.5}

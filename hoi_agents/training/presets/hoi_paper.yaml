# The paper's scale (B.3): 2048 envs, 32 steps per env and update (~65k samples), 190k
# epochs (~7 GPU-days in Isaac Gym); the dataclass defaults are the paper's values.
name: hoi_paper
kind: hoi
env: {n_envs: 2048, vec_env: subproc}
total_steps: 12451840000
checkpoint_every: 500

# The paper's scale: every other value is the dataclass default (paper §3 and B.3; ASE where
# the paper is silent), so this file only names the run and the env.
name: hand_paper
kind: hand
env: {id: "hoi_envs:HandPrior-v0"}

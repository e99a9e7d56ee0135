# The paper's scale: every other value is the dataclass default (paper §3 and B.3; ASE where
# the paper is silent), so this file only names the run, the env and the demo motions.
name: hand_paper
kind: hand
# The paper's hand motions are GRAB's, full of closures around objects; the open stand-in is
# the synergy clips and the grasp clips (starts from their frames too).
# The paper's 8192 envs as worlds of the batched core, stepped by MuJoCo Warp on the GPU
# (pip install 'hoi[warp]'; no GPU or no Warp is an error, never a silent CPU run).
env: {id: "hoi_envs:HandPrior-v0", kwargs: {reference_poses: "synergy+grasp"},
      vec_env: batched, backend: "mujoco_warp:cuda"}
demo_source_factory: "hoi_envs.motion.demo:hand_grasp_demo_source"

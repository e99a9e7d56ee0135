"""The adversarial skill-prior layer on SB3: discriminator + encoder, style rewards, replay, demo
source, latents, the PPO subclass.
"""

"""The adversarial skill-prior layer on SB3.

Discriminator + encoder, style rewards, replay, demo source, latents, the PPO subclass.
"""

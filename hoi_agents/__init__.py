"""SB3 extensions: AMP discriminator, ASE encoder, adversarial PPO, training and evaluation CLIs."""

"""The hand-object policy: a latent-action env over the frozen body and hand priors."""

"""The simulation core (``base``) and the three Gymnasium environments, one module each."""

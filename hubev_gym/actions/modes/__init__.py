"""The action modes, one module each (:mod:`hubev_gym.actions.registry`)."""

"""optimizers: a generic ask/tell optimizer zoo (independent of mocap_gym)."""

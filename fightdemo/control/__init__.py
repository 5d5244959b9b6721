"""Control modules: each produces a future control series for the control interface to layer."""

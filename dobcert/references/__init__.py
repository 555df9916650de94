"""references layer."""

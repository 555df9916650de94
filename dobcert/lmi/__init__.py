"""lmi layer."""

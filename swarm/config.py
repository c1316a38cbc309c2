"""The run configuration (to be filled)."""

"""mechanisms - the built-in mechanism files (package data)."""

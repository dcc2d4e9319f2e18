"""experiments - the shipped experiment files, the paper's runs (package data: codegen.experiments)."""

"""generated - the committed generated code of the built-in mechanisms (package data: codegen.generated)."""

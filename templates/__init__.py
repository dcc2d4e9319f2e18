"""templates - the Jinja templates of every generated file (package data: codegen.templates)."""

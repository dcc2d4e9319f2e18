"""spec - what a user describes: mechanisms and experiments (TOML), their validation, and the C contract's constants."""

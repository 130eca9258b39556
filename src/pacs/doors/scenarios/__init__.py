"""Built-in doors-world scenarios (TOML)."""

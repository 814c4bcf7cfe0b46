"""Files: scenario and world TOML, reference CSV, run outputs (CSV/JSON), all written atomically."""

"""The worlds shipped with situated, as YAML files."""

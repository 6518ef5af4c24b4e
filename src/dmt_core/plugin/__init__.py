"""The plugin framework: what a plugin of each kind is (interfaces), how it registers (hook
specifications), how dmt finds, validates and loads it (registry, validation, lazy loading) and
how it declares its options."""

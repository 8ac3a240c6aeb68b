//! Airframe and scenario configuration of the UAM flight stack: TOML schema and validation.

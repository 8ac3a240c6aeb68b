//! Typed iceoryx2 ports, wait loop, clocks, tracing, health and sd_notify for the UAM services.

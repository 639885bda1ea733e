//! Simulated rigs: a robot model carrying a simulated implant.

//! The other OpenSim models.

//! The wall clock handed to the NMPC solver by the commands (the math crates read no clock):
//! the agent's, so one implementation serves the services and the tools.

pub use atoc_agent::WallClock;

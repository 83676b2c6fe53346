//! Ground-truth simulation. Filled by the world-sim work.

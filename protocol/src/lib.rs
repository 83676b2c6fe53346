//! Wire protocol. Filled by the protocol work.
